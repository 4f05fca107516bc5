"""`leveling-experiment`: the paper's protocol and a payload sweep in the lockstep path."""

from .cli import main

__all__ = ["main"]
