"""The application layer: typed setup records, the replay and live commands, terminal output."""
