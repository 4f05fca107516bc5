"""Simulated manual sessions: one stretch (the shipped bag's way) against stretches side by
side on the batched plant (the study's way), in the same run.

- A session of 40 adjustments as one stretch (today's path, the baseline) and as stretches
  of 10, CPU seconds per adjustment.
- What the study does per training level: 200 adjustments in stretches of 10 and the ILSE
  training (``train_operator_model``); the issue's target is 10 s.
- The shipped session's size, 520 adjustments, recorded to a bag in stretches of 10 (the
  shipped bag itself is one stretch: regenerating it so would change its draws); the
  target is 30 s.

Times are CPU seconds of this process (the machine is shared). Run with one BLAS thread
(``make bench``).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from leveling_evaluation.experiment.training_noise import train_operator_model
from leveling_evaluation.manual_session import (
    OperatorParams,
    SessionConfig,
    record_session,
    simulate_session,
)

STRETCH = 10


def _cpu_s(fn) -> float:  # type: ignore[no-untyped-def]
    start = time.process_time()
    fn()
    return time.process_time() - start


def main() -> None:
    op = OperatorParams()

    def session(adjustments: int, stretch: int) -> None:
        config = SessionConfig(adjustments=adjustments, stretch_adjustments=stretch)
        simulate_session(config, op, 1, lambda *_: None)

    one = _cpu_s(lambda: session(40, 0)) / 40
    side = _cpu_s(lambda: session(40, STRETCH)) / 40
    print(
        f"40 adjustments: one stretch {one * 1e3:.0f} ms per adjustment, stretches of "
        f"{STRETCH} side by side {side * 1e3:.0f} ms: {one / side:.1f}x"
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "model.json")
        trained = _cpu_s(lambda: train_operator_model((0.1, 0.3), 1, path, 200, STRETCH))
        print(
            f"a study's training level (200 adjustments in stretches of {STRETCH}, ILSE): "
            f"{trained:.1f} s (target 10 s; as one stretch about {200 * one:.0f} s)"
        )
        config = SessionConfig(adjustments=520, stretch_adjustments=STRETCH)
        bag = Path(tmp) / "session"
        recorded = _cpu_s(lambda: record_session(bag, config, op, 0))
        print(
            f"520 adjustments recorded to a bag in stretches of {STRETCH}: {recorded:.1f} s "
            f"(target 30 s; as one stretch about {520 * one:.0f} s)"
        )


if __name__ == "__main__":
    main()
