"""slopeland's verification side, as stages. Dependencies point one way (tests/test_layout.py measures it)::

    utilities (jsondata, validation, options, executors, progress, outdir)
      <- cosim      co-simulation: scenario, sensors, fmi (FMU adapter), mapping, plant, touchdown, runner, trace,
                    metrics
      <- monitors   STL and metric checks: stl, requirements, verdict, results
      <- reports    view model, terminal, junit, results_json, html, plots
         recording  Rerun recordings: writer, scene, style, viewer
      <- engine     the one engine: inputs, preflight, plan, landing (the one task and outcome), fly (the worker),
                    run (executors), replay (command lines), owned (the output folder with its interrupt guard)
      <- campaign   Monte Carlo: command, prepare, sweep, tail, finish, spec, store, summary, report, wilson
         paper      the seed paper: command, runs, reference, tables, claims, figures
      <- run, verify (the commands), falsify (search for the falsifying landing: prepare, space, objective,
         optimisers, store, search, outputs, command) <- cli

Every command is options -> plan -> engine -> reports:

- ``slopeland run``: cli -> run (scenario from file/flags, or campaign.spec for ``--campaign``) -> engine.preflight
  -> engine.fly_alone (one landing in a supervised child) -> stdout / Parquet / recording.writer.
- ``slopeland verify``: cli -> verify -> monitors.requirements, cosim.scenario -> engine.preflight -> engine.fly on
  supervised processes (each worker: cosim.runner, monitors, trace + recording + scenario plot) -> the failed
  requirements' overlays on the same workers (engine.overlays) -> reports (one call: terminal, junit,
  results_json, html, comparison).
- ``slopeland campaign``: cli -> campaign.command -> campaign.prepare (campaign.spec, engine.preflight,
  campaign.store) -> campaign.sweep (engine.fly, records only) -> campaign.tail (re-simulation on the same
  workers, reports, histograms) -> campaign.finish (summary.json, campaign.html).
- ``slopeland falsify``: cli -> falsify.command -> falsify.prepare (campaign.spec, falsify.space,
  monitors.requirements, engine.preflight; falsify.store) -> falsify.search per requirement (falsify.optimisers
  asks a generation, engine.fly flies it, falsify.objective scores it) -> falsify.outputs (replays and noise
  re-check on the engine, reports.plots, recording; falsify.json).
- ``slopeland paper``: cli -> paper.command -> paper.runs (engine.fly) -> paper.tables, paper.claims,
  paper.figures.
- ``slopeland fmu check``: cli -> cosim.check; ``slopeland view``: cli -> recording.viewer.
"""
