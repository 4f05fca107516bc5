"""Benchmark of the compiled kernels (the plant's and the inclinometer's): what compiling
costs, and what it buys.

Run: ``.venv/bin/python -m tests.benchmarks.bench_kernels``.

- First run and later runs: a fresh process compiling the kernels into an empty numba
  cache (each package's ``compile_kernels``, as ``make venv`` does), then processes
  loading them from that cache, beside processes that only import the modules.
- Against the numpy code before the kernels, in the same run: the same workloads run from
  git worktrees of ``BEFORE`` (the commits before the plant's and before the sensor's
  kernels) and from this tree, in alternating processes, CPU seconds, medians of
  ``ROUNDS``: one closed-loop episode, the rig physics alone, 500 batched episodes, and a
  simulated session of 40 adjustments in stretches of 10. Skipped, with a line saying so,
  where git or a commit is missing.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BEFORE = {  # the trees compared with this one, oldest first
    "numpy plant": "eccee4555e2c14f764e441e8fb44875ff8726822",  # before the plant's kernels
    "numpy sensor": "cc6eb4207c8865606107c9571054db56a65413b8",  # before the sensor's
}
ROUNDS = 3
KERNELS = {  # what compiles them, and the import alone
    "plant": ("from cable_rig_sim.batch import compile_kernels", "import cable_rig_sim.batch"),
    "sensor": (
        "from angle_sensor_sim.model import compile_kernels",
        "import angle_sensor_sim.model",
    ),
}

# One workload per run; prints "name seconds" lines (CPU time of this process).
WORKLOAD = """
import time
import numpy as np
from cable_rig_sim.batch import RigBatch
from cable_rig_sim.params import RigParams
from leveling_evaluation.episodes import EpisodeSpec, simulate
from leveling_evaluation.manual_session import OperatorParams, SessionConfig, simulate_session

def cpu(fn):
    start = time.process_time()
    fn()
    return time.process_time() - start

one = [EpisodeSpec("t2fnn", (5.8, 2.7), seed=1)]
rng = np.random.default_rng(5)
many = [EpisodeSpec(("t2fnn", "t1fnn")[i % 2], tuple(rng.uniform(-5.5, 5.5, 2)), seed=i,
                    payload_mass_kg=float(rng.uniform(20, 80)), cog_depth_m=float(rng.uniform(0.1, 0.5)))
        for i in range(500)]
simulate(one)  # warm: imports, model loads

def physics():
    rig = RigBatch([RigParams(initial_tilt_deg=(5.8, 2.7))], [1])
    for k in range(2000):
        if k == 100:
            rig.command(np.array([[-0.0282, -0.0612]]))
        rig.step(0.01)
        rig.specific_force_m_s2

session = SessionConfig(adjustments=40, stretch_adjustments=10)
print("episode", cpu(lambda: simulate(one)))
print("physics", cpu(physics))
print("batch", cpu(lambda: simulate(many)))
print("session", cpu(lambda: simulate_session(session, OperatorParams(), 1, lambda *_: None)))
"""


def _run(code: str, env: dict[str, str]) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True
    )
    return done.stdout


def _timed_s(code: str, cache_dir: str) -> float:
    start = time.perf_counter()
    _run(code, {**os.environ, "NUMBA_CACHE_DIR": cache_dir})
    return time.perf_counter() - start


def compile_times() -> None:
    for name, (compile_, import_) in KERNELS.items():
        code = f"{compile_}; compile_kernels()"
        with tempfile.TemporaryDirectory() as cache:
            imported = statistics.median(_timed_s(import_, cache) for _ in range(3))
            first = _timed_s(code, cache)
            later = statistics.median(_timed_s(code, cache) for _ in range(3))
        print(
            f"{name} kernels: first run {first:.1f} s (compiling into an empty cache), later "
            f"runs {later:.2f} s (loading from the cache), a process only importing them "
            f"{imported:.2f} s: {later - imported:.2f} s to load"
        )


def _pythonpath(root: Path) -> str:
    return os.pathsep.join(str(p.parent) for p in sorted(root.glob("*/package.xml")))


def against_numpy() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        trees: dict[str, Path] = {}
        for label, commit in BEFORE.items():
            tree = Path(tmp) / commit[:7]
            made = subprocess.run(
                ["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), commit],
                capture_output=True, text=True,
            )  # fmt: skip
            if made.returncode != 0:
                print(f"against the {label} ({commit[:7]}): skipped (no worktree: git says "
                      f"{made.stderr.strip()[:80]!r})")  # fmt: skip
                continue
            trees[label] = tree
        trees["now"] = REPO
        figures: dict[str, dict[str, list[float]]] = {side: {} for side in trees}
        try:
            for _ in range(ROUNDS):
                for side, root in trees.items():
                    env = {
                        **os.environ,
                        "PYTHONPATH": _pythonpath(root),
                        "OPENBLAS_NUM_THREADS": "1",
                    }
                    for line in _run(WORKLOAD, env).splitlines():
                        name, seconds = line.split()
                        figures[side].setdefault(name, []).append(float(seconds))
        finally:
            for side, root in trees.items():
                if side != "now":
                    subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force",
                                    str(root)], capture_output=True)  # fmt: skip
    med = {side: {k: statistics.median(v) for k, v in f.items()} for side, f in figures.items()}
    n = med["now"]
    for label, b in ((side, m) for side, m in med.items() if side != "now"):
        print(f"against the {label} ({BEFORE[label][:7]}), same run, CPU s, medians of {ROUNDS}:")
        print(f"  one episode (20 s): {20 / b['episode']:.0f}x -> {20 / n['episode']:.0f}x real "
              f"time ({b['episode'] / n['episode']:.1f}x)")  # fmt: skip
        print(f"  rig physics alone (20 s, 10 ms steps): {20 / b['physics']:.0f}x -> "
              f"{20 / n['physics']:.0f}x real time ({b['physics'] / n['physics']:.1f}x)")  # fmt: skip
        print(f"  500 batched episodes: {500 / b['batch']:.0f} -> {500 / n['batch']:.0f} "
              f"episodes/s ({b['batch'] / n['batch']:.1f}x)")  # fmt: skip
        print(f"  session of 40 adjustments in stretches of 10: {b['session']:.1f} -> "
              f"{n['session']:.1f} s ({b['session'] / n['session']:.1f}x)")  # fmt: skip


def main() -> None:
    compile_times()
    against_numpy()


if __name__ == "__main__":
    main()
