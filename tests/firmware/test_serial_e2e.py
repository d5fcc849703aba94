"""A full ``gaitlab robot=serial`` run against the host-built firmware on a pty, read back with mcap."""

from __future__ import annotations

import json
import os
import subprocess
import re
import sys
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

# Random gaits go past the robot's default limits: clipped to them (limits=clip), not refused.
QUICK = ["budget=3", "optimiser=random", "limits=clip", "protocol.steps=40", "protocol.cycles=1",
         "protocol.rest_s=0", "operator=off"]  # unattended: test_operator_e2e.py drives the console


def gaitlab(sim, run_dir: Path, *overrides: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "GAITLAB_TRACEBACK"}
    return subprocess.run([sys.executable, "-m", "gaitlab", "robot=serial", f"robot.port={sim.link}",
                           "robot.backoff_s=0.1", *QUICK, *overrides, f"hydra.run.dir={run_dir}"],
                          capture_output=True, text=True, timeout=90, env=env)


def read_record(path: Path) -> dict[str, list[dict]]:
    topics: dict[str, list[dict]] = {}
    with path.open("rb") as handle:
        for _schema, channel, message in make_reader(handle).iter_messages():
            topics.setdefault(channel.topic, []).append(json.loads(message.data))
    return topics


@pytest.mark.parametrize("mode", ["play", "stream"])
def test_gaitlab_run_over_the_serial_robot_writes_its_record(sim, tmp_path, mode):
    proc = gaitlab(sim, tmp_path / "run", f"robot.mode={mode}", "protocol.step_period_s=0.005")
    assert proc.returncode == 0, proc.stderr[-2000:]
    record = read_record(tmp_path / "run" / "trials.mcap")
    assert [t["number"] for t in record["/trial"]] == [1, 2, 3]
    assert all(t["info"]["mode"] == mode and t["faults"] == [] for t in record["/trial"])
    # every step played, or skipped after a stall (stream mode: the host is the clock of a shared
    # machine); each trial's telemetry is the one its event names, since a stall long enough to
    # lose the link adds an /attempt (and its telemetry) before the trial's retry
    def of_trial(topic: str, trial: dict) -> dict:
        return next(m for m in record[topic] if m["of"] == {"kind": "trial", "number": trial["number"],
                                                              "attempt": trial["attempt"]})

    attempts = [(a["number"], a["outcome"]) for a in record.get("/attempt", [])]
    assert [len(of_trial("/command", t)["angles_deg"][0]) + t["info"].get("skipped_steps", 0)
            for t in record["/trial"]] == [40, 40, 40], attempts
    assert all(len(of_trial("/encoder", t)["t_s"]) for t in record["/trial"]), attempts
    assert len(record["/encoder"]) == len(record["/trial"]) + len(attempts)   # one an attempt, as recorded


def test_firmware_killed_mid_run_loses_nothing(sim, tmp_path):
    record = tmp_path / "run" / "trials.mcap"

    def crash_and_restart():
        deadline = time.monotonic() + 60
        while not record.exists() and time.monotonic() < deadline:  # the run has connected
            time.sleep(0.02)
        time.sleep(0.5)  # inside trial 0 (40 steps x 20 ms)
        sim.kill()
        time.sleep(0.5)
        sim.start()

    thread = threading.Thread(target=crash_and_restart)
    thread.start()
    try:
        proc = gaitlab(sim, tmp_path / "run", "protocol.step_period_s=0.02", "robot.reconnect_attempts=12",
                       "robot.backoff_max_s=1.0")
    finally:
        thread.join()
    assert proc.returncode == 0, proc.stderr[-2000:]
    topics = read_record(record)
    assert [t["number"] for t in topics["/trial"]] == [1, 2, 3]
    # The board died while the robot moved: a link_fault attempt, recorded, then trial 1 again.
    failed = topics["/attempt"]
    assert [(a["number"], a["outcome"]) for a in failed] == [(1, "link_fault")]
    assert "failed while the robot was moving" in failed[0]["reason"] and "(reconnect after" in failed[0]["reason"]
    # the reason names no trial of its own: the robot's 0-based index read as "trial 0" beside trial 1
    assert not re.search(r"\btrial \d", failed[0]["reason"]), failed[0]["reason"]
    # and the faults themselves are in the attempt's record, not only in its reason
    assert [(f["attempt"], f["moving"]) for f in failed[0]["faults"]] == [(1, True)]
    assert "lost the link" in failed[0]["faults"][0]["fault"] and "reconnect" in failed[0]["faults"][0]["recovery"]
    assert topics["/trial"][0]["attempt"] == 2
