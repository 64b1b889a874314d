"""Stage: Monte Carlo campaigns (``slopeland campaign``).

- :mod:`.command` the command in stages (prepare, sweep, re-simulate, outputs); :mod:`.spec` campaign specs
  and deterministic per-index draws; :mod:`.store` the append-only JSONL store with resume; :mod:`.worker` the
  sweep's unit of work; :mod:`.summary` pass rates, worst cases; :mod:`.report` campaign.html and histograms;
  :mod:`.bundle` input files travelling to remote workers; :mod:`.wilson` Wilson score intervals.
"""
