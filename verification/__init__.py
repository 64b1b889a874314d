"""slopeland's verification side, as stages. Dependencies point one way (tests/test_layout.py measures it)::

    utilities (jsondata, validation, executors, progress, outdir)
      <- cosim      co-simulation: scenario, sensors, fmi (FMU adapter), mapping, plant, touchdown, runner, trace,
                    metrics
      <- monitors   STL and metric checks: stl, requirements, verdict, results
      <- reports    view model, terminal, junit, results_json, html, plots
         recording  Rerun recordings: writer, scene, style, viewer
      <- pipeline   fly one scenario and check it (preflight, fly_and_check, Task / verify_one / run_tasks)
      <- campaign   Monte Carlo: command, spec, store, worker, summary, report, bundle, wilson
         paper      the seed paper: command, runs, reference, tables, claims, figures
      <- run, verify (the commands), falsify (search for the falsifying landing: space, objective, optimisers,
         store, search, outputs, command) <- cli

What each command passes through:

- ``slopeland run``: cli -> run (scenario from file/flags, or campaign.spec for ``--campaign``) -> cosim.plant
  + cosim.runner -> stdout / Parquet / recording.writer.
- ``slopeland verify``: cli -> verify -> monitors.requirements, cosim.scenario -> pipeline.preflight ->
  pipeline.run_tasks on executors.PebbleExecutor (each worker: cosim.runner, monitors, trace + recording) ->
  reports (terminal, junit, results_json, html, plots).
- ``slopeland campaign``: cli -> campaign.command (prepare: campaign.spec, pipeline.preflight, campaign.store;
  sweep: campaign.worker on an executor; re-simulate: pipeline.run_tasks; outputs: campaign.summary,
  campaign.report, reports).
- ``slopeland falsify``: cli -> falsify.command (prepare: campaign.spec, falsify.space, monitors.requirements,
  pipeline.preflight; falsify.store) -> falsify.search per requirement (falsify.optimisers asks a generation,
  campaign.command.sweep_scenarios flies it on an executor, falsify.objective scores it) -> falsify.outputs
  (replay with pipeline.fly_and_check, reports.plots, recording; noise re-check; falsify.json).
- ``slopeland paper``: cli -> paper.command -> paper.runs (pipeline.run_tasks) -> paper.tables, paper.claims,
  paper.figures.
- ``slopeland fmu check``: cli -> cosim.mapping; ``slopeland view``: cli -> recording.viewer.
"""
