"""slopeland: FMU-based co-simulation and requirements verification for optical-flow landing control.

Subpackages (each a top-level folder of the repository):
- ``slopeland.fmus``: C sources and build of the plant FMU (FMI 3.0 and FMI 2.0 co-simulation).
- ``slopeland.controller``: stepped controller components (INDI, touchdown strategy, PID baseline).
- ``slopeland.verification``: co-simulation runner, requirement monitors, reports, recordings, CLI.
- ``slopeland.requirements``: default requirement specs and scenario sets (TOML data).
"""

__version__ = "0.1.0"
