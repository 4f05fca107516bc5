"""``make soak``: the stack and a recorder for 30 minutes, with what an operator does meanwhile.

Payload changes every 3 minutes, a disable/enable cycle every 5, the sensor restarted at a
third and the rig at two thirds of the run. Prints resident memory and CPU of every process
over time, the achieved real-time factor, control latency (the controller's diagnostics
stamp against the /clock tick of the same simulated time, wall ms) in the first and the
last minute, stop times, and the bag's messages per topic against what was published.

    python -m tests.soak [--minutes 30] [--rtf 5] [--folder out/soak] [--engine mujoco]
"""

from __future__ import annotations

import argparse
import random
import time
from pathlib import Path
from typing import Any

from cable_rig_sim.engines import ENGINES
from leveling_common.interface import ISOLATED_DOMAIN_IDS
from tests.soak.operator import PAYLOADS, Operator, applied
from tests.soak.stack import Stack, cpu_percent, growth_mb


def main() -> None:
    p = argparse.ArgumentParser(prog="make soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=30.0)
    # 5x: what 2 cores hold with the whole stack (asked for 20, the rig achieved 3.4-3.8x).
    p.add_argument("--rtf", type=float, default=5.0, help="requested real-time factor")
    p.add_argument("--folder", type=Path, default=Path("out/soak"))
    p.add_argument("--engine", choices=ENGINES, default="native", help="the rig's engine")
    args = p.parse_args()
    folder = args.folder / time.strftime("%Y%m%d-%H%M%S")
    folder.mkdir(parents=True)
    domain_id = random.choice(ISOLATED_DOMAIN_IDS)
    stack = Stack(folder, domain_id, args.rtf, args.engine)
    total_s = 60.0 * args.minutes
    events = [(t, "payload") for t in range(180, int(total_s) - 60, 180)]
    events += [(t, "enable cycle") for t in range(300, int(total_s) - 60, 300)]
    events += [(total_s / 3, "sensor restart"), (2 * total_s / 3, "rig restart")]
    events.sort()
    print(
        f"soak: {args.minutes:g} min at real_time_factor {args.rtf:g} on the {args.engine} "
        f"engine, domain {domain_id}, {len(events)} events, logs and bag in {folder}",
        flush=True,
    )
    operator = None
    try:
        stack.start_all()
        operator = Operator(domain_id)
        time.sleep(20.0)  # warm-up, then the first minute's latency
        latency_start = operator.probe_latency(40.0)
        start = time.monotonic()
        next_print, payload_i = 0.0, 0
        while (elapsed := time.monotonic() - start) < total_s - 60.0:
            stack.sample()
            while events and events[0][0] <= elapsed:
                _, what = events.pop(0)
                if what == "payload":
                    mass, cog = PAYLOADS[payload_i % len(PAYLOADS)]
                    payload_i += 1
                    answer = operator.set_payload(mass, cog)
                    result = "ok" if applied(answer) else f"failed: {answer}"
                    what += f" {mass:g} kg {cog}: {result}"
                elif what == "enable cycle":
                    answers = [operator.set_enabled(False)]
                    time.sleep(2.0)
                    answers.append(operator.set_enabled(True))
                    ok = all("success=True" in a for a in answers)
                    what += ": ok" if ok else f": failed: {answers}"
                else:
                    name = what.split()[0]
                    stack.stop(name)
                    stack.start(name)
                print(f"  {elapsed:6.0f} s: {what}", flush=True)
            if elapsed >= next_print:
                next_print += 300.0
                print(
                    f"  {elapsed:6.0f} s: "
                    + ", ".join(
                        f"{n} {p.samples[-1].rss_mb:.1f} MB"
                        for n, p in stack.processes.items()
                        if p.samples
                    ),
                    flush=True,
                )
            time.sleep(5.0)
        stack.sample()
        latency_end = operator.probe_latency(40.0)
        stack.stop_all()
    finally:
        if operator is not None:
            operator.close()
        stack.kill_all()
    report(stack, latency_start, latency_end, args.rtf)


def _growth(samples: list[Any], warmup_s: float) -> str:
    """Growth after warm-up, or "-" when a late restart left too few samples."""
    try:
        return f"{growth_mb(samples, warmup_s):+.2f}"
    except ValueError:
        return "-"


def report(
    stack: Stack,
    start: tuple[int, float, float],
    end: tuple[int, float, float],
    rtf: float,
) -> None:
    from leveling_bag import BagReader

    with (stack.folder / "samples.csv").open("w") as out:  # every sample, for plots
        out.write("process,wall_s,rss_mb,cpu_s\n")
        for name, proc in stack.processes.items():
            for x in proc.samples:
                out.write(f"{name},{x.wall_s:.1f},{x.rss_mb:.2f},{x.cpu_s:.2f}\n")
    print(
        "\nprocess      RSS first -> last (MB)  growth after 60 s of its last start (MB)  CPU (% of a core)  stops (s)"
    )
    for name, p in stack.processes.items():
        live = [s for s in p.samples if s.wall_s >= p.started_s]
        print(
            f"{name:12s} {live[0].rss_mb:7.1f} -> {live[-1].rss_mb:7.1f}"
            f"  {_growth(live, p.started_s + 60.0):>22s}  {cpu_percent(live):17.0f}"
            f"  {', '.join(f'{s:.2f}' for s in p.stop_s)}  exit {', '.join(map(str, p.codes))}"
        )
    rig_lives = stack.processes["rig"].lives
    sim_s = sum(float(life["s"]) for life in rig_lives)
    wall_s = sum(stack.processes["rig"].alive_s)
    print(
        f"real-time factor: asked {rtf:g}, achieved {sim_s / wall_s:.2f} "
        f"({sim_s:.0f} simulated s in {wall_s:.0f} wall s, {len(rig_lives)} rig lives)"
    )
    for label, (n, med, worst) in (("first minute", start), ("last minute", end)):
        print(f"control latency, {label}: N = {n}, median {med:.1f} ms, max {worst:.1f} ms (wall)")
    counts: dict[str, int] = {}
    with BagReader(stack.bag) as reader:
        for m in reader.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
    published = {
        "/rig/imu": sum(int(life["steps"]) for life in rig_lives),
        "/rig/inclination": sum(int(x["published"]) for x in stack.processes["sensor"].lives),
        "/rig/position_commands": sum(
            int(x["commands"]) for x in stack.processes["controller"].lives
        ),
    }
    for topic, n in published.items():
        print(
            f"{topic}: {counts.get(topic, 0)} in the bag of {n} published "
            f"({n - counts.get(topic, 0)} missing, restarts included)"
        )


if __name__ == "__main__":
    main()
