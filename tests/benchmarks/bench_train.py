"""Training from a bag: CDR decoding and the whole ``t2fnn-train bags/manual_session``, each
against today's path (rclpy's deserialize_message of every message) in the same run.

- Decoding: the raw CDR of the two topics pair extraction reads (about 207,000 messages),
  decoded a topic at once (training.cdr) vs one rclpy message object each.
- Reading: iterating ``BagReader.messages`` over those topics (the bag library's part).
- Whole command: ``train_from_bag`` (read, decode, extract, train, figures, tables) with
  today's reading and with the new one, plus a fresh interpreter running the command (what
  a user waits for, imports included). Run with one BLAS thread (``make bench``). Times
  are CPU seconds (user + system, best of a few runs): the machine is shared.
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
from pathlib import Path
from unittest import mock

import numpy as np

from leveling_bag.reader import BagReader
from leveling_training import pairs, train
from leveling_training.cdr import decode_joint_states, decode_vector3_stamped

BAG = Path(__file__).resolve().parents[2] / "bags" / "manual_session"
ANGLES, JOINTS = "/rig/inclination", "/rig/joint_states"


def rclpy_bag_series(path: Path, angle_topic: str = ANGLES, joint_topic: str = JOINTS):
    """Today's reading: every message through rclpy, fields picked from the objects."""
    with BagReader(path) as bag:
        t0 = bag.start_ns
        at, theta, jt, rows = [], [], [], []
        for m, msg in bag.decoded([angle_topic, joint_topic]):
            t = (m.log_time_ns - t0) * 1e-9
            if m.topic == angle_topic:
                at.append(t)
                theta.append((msg.vector.x, msg.vector.y))
            else:
                names = list(msg.name)
                k = (names.index("unit_x"), names.index("unit_y"))
                vel = (
                    [msg.velocity[i] for i in k]
                    if len(msg.velocity) == len(names)
                    else [np.nan] * 2
                )
                jt.append(t)
                rows.append([msg.position[k[0]], msg.position[k[1]], *vel])
    joint = np.array(rows, float)
    return (
        pairs.AngleSeries(np.array(at), np.degrees(np.array(theta))),
        pairs.JointSeries(np.array(jt), joint[:, :2], joint[:, 2:]),
    )


def best_s(fn, repeats: int) -> float:
    """The least CPU time of ``repeats`` calls, this process and its children (one core: the
    machine's other load does not count)."""
    times = []
    for _ in range(repeats):
        start = _cpu_s()
        fn()
        times.append(_cpu_s() - start)
    return min(times)


def _cpu_s() -> float:
    me, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    if not BAG.is_dir():
        print(f"{BAG} missing: nothing to measure")
        return
    with BagReader(BAG) as bag:
        datas: dict[str, list[bytes]] = {ANGLES: [], JOINTS: []}
        for m in bag.messages([ANGLES, JOINTS]):
            datas[m.topic].append(m.data)
    n = sum(map(len, datas.values()))
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    def rclpy_decode() -> None:
        for d in datas[ANGLES]:
            deserialize_message(d, Vector3Stamped)
        for d in datas[JOINTS]:
            deserialize_message(d, JointState)

    def fast_decode() -> None:
        decode_vector3_stamped(datas[ANGLES])
        decode_joint_states(datas[JOINTS], ("unit_x", "unit_y"))

    old = best_s(rclpy_decode, 2)
    new = best_s(fast_decode, 5)
    print(
        f"decode {n} messages:  {new * 1e3:7.1f} ms ({n / new / 1e6:5.1f} M msg/s)   "
        f"rclpy {old * 1e3:7.0f} ms ({n / old / 1e3:5.0f} k msg/s)   speed-up {old / new:5.0f}x"
    )

    def read_only() -> None:
        with BagReader(BAG) as bag:
            for _ in bag.messages([ANGLES, JOINTS]):
                pass

    print(f"BagReader.messages, 2 topics: {best_s(read_only, 2):6.2f} s (the bag library's part)")

    with tempfile.TemporaryDirectory() as tmp:
        options = train.TrainOptions()
        out = Path(tmp) / "out"
        new = best_s(lambda: train.train_from_bag(BAG, out, options), 2)
        with mock.patch.object(train, "read_bag_series", rclpy_bag_series):
            old = best_s(lambda: train.train_from_bag(BAG, out, options), 1)
        print(
            f"train_from_bag:        {new:6.2f} s   with rclpy decoding {old:6.2f} s   "
            f"speed-up {old / new:4.1f}x"
        )
        command = [sys.executable, "-m", "leveling_training.train", str(BAG)]
        cli = best_s(
            lambda: subprocess.run([*command, "--out", str(out)], check=True, capture_output=True),
            2,
        )
        print(f"t2fnn-train {BAG.name}, fresh process: {cli:6.2f} s CPU   (target <= 3 s)")


if __name__ == "__main__":
    main()
