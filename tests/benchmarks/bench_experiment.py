"""The experiments' runner (`leveling-experiment paper`, `sweep`) against the per-episode
lockstep path it replaced, in the same run, one process each (``jobs=1``).

An episode is the paper protocol's: 30 s simulated from one of its four starts with the
shipped networks, rig physics at 10 ms, sensor at 20 Hz, controller at 50 Hz. The runner
batches the runs (episodes.simulate); the baseline runs one `lockstep.run_episode` each.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from leveling_evaluation.episodes import _reference_simulate
from leveling_evaluation.experiment.paper import paper_specs
from leveling_evaluation.experiment.runs import run_all, run_one
from leveling_evaluation.experiment.sweep import sweep_specs


def _cpu_s(run: Callable[[], object]) -> float:
    start = time.process_time()
    run()
    return time.process_time() - start


def main() -> None:
    specs = paper_specs(seed=9)
    run_one(specs[0])  # warm: model loads and code paths
    alone = _cpu_s(lambda: [_reference_simulate([s.episode()]) for s in specs])
    batched = _cpu_s(lambda: run_all(specs, 1, "bench"))
    print(
        f"paper protocol ({len(specs)} runs of 30 s), CPU s: per-episode path {alone:5.1f}, "
        f"runner {batched:5.1f} ({alone / batched:4.1f}x; "
        f"{30.0 * len(specs) / batched:5.0f}x real time)"
    )
    sweep = sweep_specs(40, seed=3)  # T2FNN, T1FNN and the PI baseline per payload
    batched = _cpu_s(lambda: run_all(sweep, 1, "bench"))
    print(
        f"sweep, {len(sweep)} runs (40 payloads x 3 controllers): runner {batched:5.1f} CPU s, "
        f"{len(sweep) / batched:5.1f} runs/s on one core"
    )


if __name__ == "__main__":
    main()
