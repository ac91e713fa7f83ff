"""The command line: parses, calls the stages, prints and writes (the only writer)."""

from .main import main

__all__ = ["main"]
