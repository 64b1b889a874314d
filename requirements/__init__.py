"""Default requirement specs and scenario sets (TOML data files shipped with the package)."""
