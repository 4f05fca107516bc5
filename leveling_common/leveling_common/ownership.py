"""One source of commands at a time: who owns a command topic (pure).

Anyone on a ROS graph can publish on a rig's command topic, and Fast DDS from PyPI has no
security to stop them; two commanders fight (the units reverse and the payload never
settles). So the first publisher heard owns the topic until it has been silent for
``timeout_s`` or releases it; commands from any other publisher are refused and counted,
and who else is talking (within ``window_s``) is known for diagnostics.

Publishers are told apart by their GID (bytes); times are the caller's clock, in s.
"""

from __future__ import annotations


class CommandOwnership:
    """The owner of one command topic and the rejected others."""

    def __init__(self, timeout_s: float, window_s: float = 1.0) -> None:
        self.timeout_s, self.window_s = timeout_s, window_s
        self.owner: bytes | None = None
        self.rejected = 0
        self._owner_heard_s = 0.0
        self._others: dict[bytes, float] = {}  # GID -> last time heard

    def offer(self, sender: bytes, t_s: float) -> bool:
        """A command from ``sender`` at ``t_s``: True if it is to be obeyed (its owner's)."""
        if self.owner is None or t_s - self._owner_heard_s > self.timeout_s:
            self.owner = sender
            self._others.pop(sender, None)
        if sender == self.owner:
            self._owner_heard_s = t_s
            return True
        self.rejected += 1
        self._others[sender] = t_s
        return False

    def release(self, sender: bytes) -> bool:
        """The owner gives the topic up (anyone else's release is ignored); True if it did."""
        if sender != self.owner:
            return False
        self.owner = None
        return True

    def competitors(self, t_s: float) -> int:
        """How many other publishers were refused within the last ``window_s``."""
        return sum(1 for heard_s in self._others.values() if t_s - heard_s <= self.window_s)
