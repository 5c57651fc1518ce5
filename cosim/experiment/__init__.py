"""The experiment file: its schema, its loading (an SSP system flattened in) and its names bound to FMU variables."""
