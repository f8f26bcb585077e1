"""Array files, sidecars and presets: reading and writing the TOML that describes a run."""
