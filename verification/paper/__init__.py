"""Stage: the seed paper reproduced (``slopeland paper``).

- :mod:`.command` the command; :mod:`.runs` the experiments flown through the engine; :mod:`.reference` the
  published numbers and the experiments' scenario ids; :mod:`.tables`, :mod:`.claims`, :mod:`.figures` what is
  written from the runs.
"""
