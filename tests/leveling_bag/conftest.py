"""The bag tests' lines in pytest's terminal summary (shown by `make test`, which runs -q)."""

from __future__ import annotations

from typing import Any

from .corpus import REPORT


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """Print the corruption corpus counts after the run."""
    if REPORT:
        terminalreporter.write_sep("-", "bag damage handling")
        for line in REPORT:
            terminalreporter.write_line(line)
