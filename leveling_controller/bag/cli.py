"""What every bag command line shares: one-line errors and a clean Ctrl-C."""

from __future__ import annotations

import sys
from collections.abc import Callable

from .errors import BagError


def run_cli(prog: str, body: Callable[[], int]) -> int:
    """Run a command's body; a BagError becomes one line on stderr and exit code 1.

    Ctrl-C outside the command's own handling exits 130 without a traceback.
    """
    try:
        return body()
    except BagError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
