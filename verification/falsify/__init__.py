"""Stage: falsification (``slopeland falsify``): search a campaign spec's scenario space for a landing that breaks
a requirement, with an optimiser over the normalised box, every landing streamed to an append-only store.

- :mod:`.space`: the search space of a campaign spec (searched, fixed and enumerated dimensions, [0, 1]^d);
- :mod:`.objective`: the scalar objective of a landing record (margins, not-evaluable and errored landings);
- :mod:`.optimisers`: CMA-ES (``cma``), differential evolution (SciPy), uniform random search, PSY-TaLiRo's
  dual annealing (optional), all behind one generation-at-a-time interface;
- :mod:`.store`: ``manifest.json`` + ``results.jsonl`` (resume) and the output folder's lock;
- :mod:`.search`: one search (a requirement or the combined objective, on one enumerated point): flies each
  generation on an executor, answers from the store on resume, counts simulations;
- :mod:`.noise`: the noise re-check of a falsifying case and its label (``robust`` / ``seed-specific``);
- :mod:`.convergence`: ``convergence.png``, one panel per requirement in its own unit;
- :mod:`.outputs`: ``falsify.json``, ``falsifying/<ID>.toml`` with trace, plot, recording, ``closest/<ID>.toml``;
- :mod:`.command`: the command (preflight, searches, noise re-check, outputs, exit code).

Format and rules: docs/falsification.md. Uses :mod:`..campaign` (specs, sweep worker, store) and the executors;
nothing imports this stage back.
"""
