"""Stage: co-simulation of one landing (FMU plant + stepped controller), producing a trace.

- :mod:`.scenario` scenarios as validated data; :mod:`.sensors` the seeded sensor layer between truth and
  controller;
- :mod:`.fmi` the FMPy adapter (one FMU instance, one status policy); :mod:`.mapping` binding an FMU to the
  plant contract; :mod:`.plant` a bound FMU seen in contract units; :mod:`.touchdown` touchdown located between
  steps for plants without a contact output;
- :mod:`.runner` the master loop; :mod:`.trace` the trace and its one schema; :mod:`.metrics` the metrics
  summary of a landing.
"""
