"""A study on a Dask cluster gives exactly the numbers of the local run.

The cluster is real and local: one `dask scheduler` and two `dask worker` processes
(one process, one thread each), on 127.0.0.1 only, on ports the system picks, with no
dashboard; they are stopped at the end whatever happens, and every wait is bounded.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from leveling_evaluation.experiment import study
from leveling_evaluation.experiment.study_spec import parse_spec

pytestmark = pytest.mark.slow  # processes and closed-loop episodes

DASK = str(Path(sys.executable).with_name("dask"))
START_TIMEOUT_S = 60.0


def _start(args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    with log.open("w") as out:
        return subprocess.Popen(
            [DASK, *args], stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )


def _killpg(pgid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):  # the group is empty already
        os.killpg(pgid, sig)


def _stop(procs: list[subprocess.Popen]) -> None:
    """SIGTERM each process group we started (worker nannies have children), then SIGKILL.

    Every group is signalled, also one whose leader has exited: its children may live on.
    """
    for p in reversed(procs):
        _killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 15.0
    for p in procs:
        try:
            p.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            _killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=5.0)
    for p in procs:  # whatever is left in a group once its leader is gone
        _killpg(p.pid, signal.SIGKILL)


@pytest.fixture
def cluster(tmp_path: Path):
    """The scheduler's address, with two workers connected."""
    from distributed import Client

    scheduler_file = tmp_path / "scheduler.json"
    procs = [
        _start(
            [
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(scheduler_file),
            ],
            tmp_path / "scheduler.log",
        )
    ]
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            procs.append(
                _start(
                    [
                        "worker",
                        address,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--host",
                        "127.0.0.1",
                        "--no-dashboard",
                        "--death-timeout",
                        "60",
                        "--local-directory",
                        str(tmp_path / f"worker{i}"),
                    ],
                    tmp_path / f"worker{i}.log",
                )
            )
        with Client(address, timeout="30s", set_as_default=False) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
            yield address, client
    finally:
        _stop(procs)


def test_a_study_on_a_dask_cluster_equals_the_local_run(tmp_path: Path, cluster) -> None:
    address, client = cluster
    spec = parse_spec(
        {
            "episodes": 8,
            "duration_s": 3.0,
            "bootstrap": 200,
            "batch_pairs": 2,
            "protocol_repeats": 20,
            "starts_deg": [[5.8, 2.7], [-5.0, -5.0]],
            "defaults": {},
            "training_adjustments": 6,
            "factors": [{"name": "payload mass", "field": "payload_mass_kg", "levels": [[20, 80]]}],
        }
    )
    remote = study.run_study(tmp_path / "dask", spec, seed=4, scheduler=address)
    assert len(client.scheduler_info()["workers"]) == 2
    local = study.run_study(tmp_path / "local", spec, seed=4, jobs=1)
    assert remote["complete"] and len(remote["conditions"]) == 2
    assert remote["conditions"] == local["conditions"]
    # The same on the MuJoCo engine (short: a MuJoCo episode costs about 50 native ones).
    mujoco = dataclasses.replace(spec, engine="mujoco", episodes=4, duration_s=1.0, batch_pairs=1)
    remote = study.run_study(tmp_path / "dask_mujoco", mujoco, seed=4, scheduler=address)
    local = study.run_study(tmp_path / "local_mujoco", mujoco, seed=4, jobs=1)
    assert remote["engine"] == "mujoco" and remote["complete"]
    assert remote["conditions"] == local["conditions"]


def _alive(pid: int) -> bool:
    """Whether pid runs (a zombie nobody reaps has stopped running)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def test_stop_ends_a_group_whose_leader_has_already_exited(tmp_path: Path) -> None:
    pid_file = tmp_path / "child.pid"
    stubborn = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(60)"
    leader_code = (
        "import subprocess, sys; "
        f"p = subprocess.Popen([sys.executable, '-c', {stubborn!r}]); "
        f"open({str(pid_file)!r}, 'w').write(str(p.pid))"
    )
    leader = subprocess.Popen([sys.executable, "-c", leader_code], start_new_session=True)
    leader.wait(timeout=30)  # gone; its child lives on in the group
    child = int(pid_file.read_text())
    try:
        assert _alive(child)
        _stop([leader])
        deadline = time.monotonic() + 5.0
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child)
    finally:
        if _alive(child):
            os.kill(child, signal.SIGKILL)
