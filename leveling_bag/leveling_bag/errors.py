"""The bag tools' one exception type, and the open/close context manager of readers and writers."""

from __future__ import annotations

from typing import Self


class BagError(Exception):
    """A bag cannot be read or written; the message names the file and what is wrong.

    The command-line tools print it as one line and exit non-zero, never a traceback.
    """


class OpenClose:
    """A context manager over ``open()`` and ``close()``: ``__init__`` only validates.

    Readers and writers of the library share it, so ``with BagReader(p) as bag`` and
    ``with BagWriter(p) as bag`` open on entry and close however the block ends.
    """

    def open(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
