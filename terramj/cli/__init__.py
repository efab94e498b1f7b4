"""terramj command line: ``terramj SUBCOMMAND`` (also ``python -m terramj``)."""

from terramj.cli.main import main

__all__ = ["main"]
