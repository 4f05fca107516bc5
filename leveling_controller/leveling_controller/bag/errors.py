"""The one exception type of the bag tools."""

from __future__ import annotations


class BagError(Exception):
    """A bag cannot be read or written; the message names the file and what is wrong.

    The command-line tools print it as one line and exit non-zero, never a traceback.
    """
