"""What the node benchmarks share: a process's CPU time, its share while this process spins,
and a node started on rclpy's single-threaded executor (the same-run baseline)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process and its waited-for children (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return sum(int(f) for f in fields[11:15]) / os.sysconf("SC_CLK_TCK")


def cpu_share_while_spinning(
    pid: int, executor: Any, seconds: float, timeout_s: float = 0.01
) -> float:
    """CPU share of process ``pid`` over ``seconds`` of wall time while ``executor`` spins."""
    cpu0, wall0 = cpu_s(pid), time.monotonic()
    while time.monotonic() - wall0 < seconds:
        executor.spin_once(timeout_sec=timeout_s)
    return (cpu_s(pid) - cpu0) / (time.monotonic() - wall0)


def on_single_threaded_executor(prog: str, node_module: str) -> list[str]:
    """The command line of ``node_module``'s node on rclpy's single-threaded executor instead
    of the one its NODE_SPEC names (the executor the nodes had before the events executor)."""
    return [
        sys.executable,
        "-c",
        f"import dataclasses, sys; import {node_module} as n; "
        "n.NODE_SPEC = dataclasses.replace(n.NODE_SPEC, make_executor=None); "
        "from leveling_common.node_main import run_node; "
        f"run_node({prog!r}, {node_module!r}, sys.argv)",
    ]
