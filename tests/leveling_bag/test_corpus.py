"""Every bag tool on every variant of the corruption corpus (`corpus.py`).

Each run is bounded in time and must end with correct output or a one-line error: no
traceback, no hang, no message delivered from a chunk that fails its CRC, and after
bag-recover rosbags reads at least every message the independent scan finds intact.
The counts are printed in the terminal summary of `make test` (see conftest.py).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import traceback
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from leveling_bag import info, play, recover
from leveling_bag.errors import BagError
from leveling_bag.play import Player
from leveling_bag.reader import BagReader
from leveling_evaluation import replay_cli

from .corpus import REPORT, Variant, intact_messages, make_variants
from .helpers import CaptureNode

pytestmark = pytest.mark.slow  # about a thousand tool runs

BOUND_S = 30  # a run taking longer counts as a hang


class Hang(BaseException):
    """A run overran its bound (BaseException: no `except Exception` in a tool swallows it)."""


@contextlib.contextmanager
def bounded(seconds: float) -> Iterator[None]:
    def on_alarm(_signum: int, _frame: object) -> None:
        raise Hang

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@dataclass
class Run:
    """The outcome of one tool on one variant."""

    rc: int | None = None
    out: str = ""
    err: str = ""
    crash: str = ""  # a traceback, or "hang"

    @property
    def clean_error(self) -> bool:
        return self.rc == 1 and self.err.count("\n") == 1 and ": error: " in self.err


def run(command: Callable[[], Any]) -> Run:
    """Call a tool's main in-process with output captured, bounded, signals restored."""
    result = Run()
    out, err = io.StringIO(), io.StringIO()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), bounded(BOUND_S):
            result.rc = command()
    except SystemExit as exc:
        result.rc = exc.code if isinstance(exc.code, int) else 2
    except Hang:
        result.crash = "hang"
    except BaseException:
        result.crash = traceback.format_exc()
    finally:
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
    result.out, result.err = out.getvalue(), err.getvalue()
    if "Traceback" in result.err and not result.crash:
        result.crash = result.err
    return result


def as_tool(name: str, body: Callable[[], int]) -> Callable[[], int]:
    """A library call as a command would run it: a BagError is one line and exit code 1."""

    def command() -> int:
        try:
            return body()
        except BagError as exc:
            print(f"{name}: error: {exc}", file=sys.stderr)
            return 1

    return command


def rosbags_messages(path: Path) -> Counter[tuple[int, bytes]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return Counter((t, bytes(raw)) for _, t, raw in reader.messages())


@dataclass
class Tally:
    checks: int = 0
    tools: set[str] = field(default_factory=set)
    clean_errors: int = 0
    recoveries: int = 0
    recovered: int = 0
    independent: int = 0
    failures: list[str] = field(default_factory=list)

    def check(self, variant: Variant, tool: str, r: Run, ok: bool = True, why: str = "") -> Run:
        self.checks += 1
        self.tools.add(tool.split(":")[0])
        self.clean_errors += r.clean_error
        if r.crash:
            self.failures.append(f"{variant.name} / {tool}: {r.crash.strip().splitlines()[-1]}")
        elif not (r.rc == 0 or r.clean_error):
            self.failures.append(f"{variant.name} / {tool}: rc {r.rc}, stderr {r.err!r}")
        elif r.rc == 0 and not ok:
            self.failures.append(f"{variant.name} / {tool}: wrong output: {why}")
        return r


def _messages_line(text: str) -> int | None:
    match = re.search(r"^Messages:\s+(\d+)", text, re.MULTILINE)
    return int(match[1]) if match else None


def _tools(variant: Variant, intact: Counter[tuple[int, bytes]], tally: Tally, work: Path) -> None:
    path = str(variant.path)
    payloads = Counter(data for (_, data), n in intact.items() for _ in range(n))

    got: list[Counter] = []

    def read(on_damage: Any = None) -> int:
        got.clear()
        with BagReader(variant.path, on_damage=on_damage) as bag:
            got.append(Counter((m.log_time_ns, m.data) for m in bag.messages()))
        return 0

    # Refusing damage, the reader delivers everything (nothing was damaged) or raises.
    r = run(as_tool("reader", read))
    tally.check(variant, "reader", r, bool(got) and got[0] == intact, "not the intact messages")
    r = run(as_tool("reader", lambda: read(lambda _damage: None)))
    tally.check(
        variant, "reader skipping damage", r, bool(got) and not got[0] - intact, "damaged data"
    )
    r = run(lambda: info.main([path]))
    healthy = "Damage:" not in r.out
    tally.check(
        variant,
        "bag-info",
        r,
        not healthy or _messages_line(r.out) == intact.total(),
        f"healthy count {_messages_line(r.out)} of {intact.total()} readable",
    )
    fast = ["--rate", "1000000", "--wait-for-subscribers", "0"]
    r = tally.check(variant, "bag-play", run(lambda: play.main([path, *fast])))
    if variant.kind == "timestamps" and variant.name != "timestamp_overlap":
        tally.check(variant, "bag-play: gap", r, "log-time gaps above" in r.err, "gap not reported")
    tally.check(
        variant, "bag-play --skip-damaged", run(lambda: play.main([path, *fast, "--skip-damaged"]))
    )
    node = CaptureNode()

    def play_captured() -> int:
        with BagReader(variant.path, on_damage=lambda _d: None) as bag:
            Player(node, bag, rate=1e9).play()
        return 0

    r = run(as_tool("player", play_captured))
    tally.check(variant, "Player", r, not Counter(node.sent) - payloads, "published damaged data")
    r = tally.check(variant, "leveling-replay", run(lambda: replay_cli.main([path])))
    if "--skip-damaged" in r.err:  # elsewhere it would repeat the run above
        r = run(lambda: replay_cli.main([path, "--skip-damaged"]))
        tally.check(variant, "leveling-replay --skip-damaged", r)
    copy = work / variant.path.name
    if variant.path.is_dir():
        shutil.copytree(variant.path, copy)
    elif variant.path.exists():
        shutil.copy(variant.path, copy)
    r = run(lambda: recover.main([str(copy)]))
    tally.independent += intact.total()
    if r.rc == 0 and not r.crash:
        tally.recoveries += 1
        after = rosbags_messages(copy)
        tally.recovered += after.total()
        lost, extra = intact - after, after - intact
        tally.check(variant, "bag-recover", r, not lost, f"rosbags misses {lost.total()} intact")
        tally.check(variant, "bag-recover", r, not extra, f"{extra.total()} not from intact chunks")
        with BagReader(copy) as bag:
            tally.check(variant, "bag-recover: result", Run(rc=0), not bag.check(), "damaged")
    else:
        tally.check(variant, "bag-recover", r, True)
        if r.clean_error and intact.total():
            tally.failures.append(f"{variant.name} / bag-recover refused {intact.total()} intact")


def test_every_tool_on_every_variant(tmp_path: Path) -> None:
    variants = make_variants(tmp_path / "corpus")
    assert len(variants) >= 100
    tally = Tally()
    for variant in variants:
        work = tmp_path / "work" / variant.name
        work.mkdir(parents=True)
        _tools(variant, intact_messages(variant.path), tally, work)
    REPORT.append(
        f"bag corruption corpus: {len(variants)} variants, {len(tally.tools)} tools "
        f"({', '.join(sorted(tally.tools))}), {tally.checks} checks; "
        f"{tally.clean_errors} clean one-line errors; {len(tally.failures)} failures "
        f"(tracebacks, hangs, damaged deliveries, losses); {tally.recoveries} recoveries, "
        f"{tally.recovered} messages read back by rosbags against {tally.independent} "
        "found intact by the independent scan"
    )
    assert not tally.failures, "\n".join(tally.failures[:30])


@pytest.mark.parametrize(
    "kind", ["chunk_flip", "cut_after_bad_chunk", "summary_flip", "compression", "not_mcap"]
)
def test_installed_commands_exit_cleanly(tmp_path: Path, kind: str) -> None:
    """As processes: exit code 0 or 1 and no traceback (what in-process runs cannot see)."""
    variant = next(v for v in make_variants(tmp_path / "corpus") if v.kind == kind)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")
    bin_dir = Path(sys.executable).parent
    for argv in (
        ["bag-info"],
        ["bag-play", "--rate", "1000000", "--wait-for-subscribers", "0"],
        ["leveling-replay"],
        ["bag-recover"],
    ):
        done = subprocess.run(
            [str(bin_dir / argv[0]), str(variant.path), *argv[1:]],
            capture_output=True,
            text=True,
            timeout=BOUND_S * 2,
            env=env,
        )
        assert done.returncode in (0, 1), (argv, done.stderr)
        assert "Traceback" not in done.stderr, (argv, done.stderr)
        if done.returncode:
            assert done.stderr.count("\n") == 1 and ": error: " in done.stderr, done.stderr
