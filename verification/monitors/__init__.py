"""Stage: requirement monitors on a trace, producing verdicts.

- :mod:`.stl` the bounded discrete-time STL monitor (RTAMT syntax); :mod:`.requirements` requirements as data
  (loading, validation, metric and temporal checks); :mod:`.sources` where their files are (light: no parser);
  :mod:`.verdict` one (requirement, scenario) outcome; :mod:`.results` the results of a run (scenario results
  gathered).
"""
