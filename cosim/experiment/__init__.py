"""The experiment file: its schema (validated on load) and its names bound to FMU variables."""
