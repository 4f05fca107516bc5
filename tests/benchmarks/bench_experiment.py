"""Lockstep runner throughput: episodes per second, one process and over the process pool.

An episode is the paper protocol's: 30 s simulated from (5.8, 2.7) deg with the shipped
T2FNN, rig physics at 10 ms, sensor at 20 Hz, controller at 50 Hz.
"""

from __future__ import annotations

import os
import time

from leveling_evaluation.experiment.paper import paper_specs
from leveling_evaluation.experiment.runs import RunSpec, run_all, run_one


def main() -> None:
    spec = RunSpec("t2fnn", (5.8, 2.7), seed=1)
    run_one(spec)  # warm: model load and code paths
    n = 10
    start = time.perf_counter()
    for i in range(n):
        run_one(RunSpec("t2fnn", (5.8, 2.7), seed=i))
    one = n / (time.perf_counter() - start)
    print(f"lockstep episodes, one process:   {one:6.2f} /s  ({30.0 * one:6.0f}x real time)")
    jobs = os.cpu_count() or 1
    specs = paper_specs(seed=9)
    start = time.perf_counter()
    run_all(specs, jobs, "bench")
    wall = time.perf_counter() - start
    print(
        f"paper protocol (40 episodes) over {jobs} processes: {wall:5.1f} s, {len(specs) / wall:6.2f} episodes/s"
    )


if __name__ == "__main__":
    main()
