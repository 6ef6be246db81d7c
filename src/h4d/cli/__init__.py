"""Command-line interface: one entry point `h4d` with subcommands (see main.py)."""
