"""Serial robot over a pseudo-terminal: table upload time and step-timing jitter, play vs stream.

    firmware/ci.sh   # or: cmake -G Ninja -S firmware -B firmware/build && ninja -C firmware/build
    python benchmarks/serial_link.py [--trials 2] [--steps 200] [--period 0.025] [--delays 0,30]

Step times are taken where the servos are driven: the simulator traces every servo write with
its own clock (``gaitlab-sim --trace``), so play (the board's timer) and stream (the host's
set_servo per step, as the seed report did) are measured the same way. Each run is repeated
with the simulator holding the host's bytes a random 0..D ms (``--rx-delay-ms``), the latency
jitter of a Bluetooth SPP link.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "firmware"))

from firmware_support import Simulator, simulator_binary  # noqa: E402

from gaitlab.contracts import JointTable, Protocol  # noqa: E402
from gaitlab.plugins.robots.serial import SerialConfig, SerialRobot  # noqa: E402
from gaitlab.plugins.robots.serial.protocol import table_chunks  # noqa: E402
from gaitlab.plugins.robots.serial.robot import JOINTS  # noqa: E402


def table(steps: int) -> JointTable:
    u = np.arange(steps)[:, None] / steps
    # 60-120 deg: inside every servo's default limits (benchmarks/servo_limits.py)
    return JointTable(90 + 30 * np.sin(2 * np.pi * (u + np.arange(6) / 6)), JOINTS)


def step_times(trace: Path, start: int, end: int) -> np.ndarray:
    """Seconds of each servo-0 write in trace lines [start, end), the closing rest pose dropped."""
    lines = trace.read_text().splitlines()[start:end]
    t = np.array([int(line.split()[0]) for line in lines if line.split()[1] == "0"], dtype=np.int64)
    return np.unwrap(t[:-1].astype(float), period=2.0**32) * 1e-6


def jitter(t: np.ndarray, period: float) -> dict[str, float]:
    schedule_error = (t - t[0]) - np.arange(len(t)) * period
    interval = np.diff(t) - period
    return {"steps": len(t), "interval_sd_ms": interval.std() * 1e3, "interval_max_ms": np.abs(interval).max() * 1e3,
            "drift_end_ms": schedule_error[-1] * 1e3, "p99_lateness_ms": np.percentile(schedule_error, 99) * 1e3}


def run_mode(sim: Simulator, trace: Path, mode: str, protocol: Protocol, trials: int) -> list[dict[str, float]]:
    results = []
    with SerialRobot(SerialConfig(port=str(sim.link), mode=mode)) as robot:
        for i in range(trials):
            start = len(trace.read_text().splitlines())
            robot.run_trial(table(protocol.steps), protocol, i)
            time.sleep(0.05)
            results.append(jitter(step_times(trace, start, len(trace.read_text().splitlines())),
                                  protocol.step_period_s))
    return results


def upload_times(sim: Simulator, steps: int, repeats: int) -> np.ndarray:
    robot = SerialRobot(SerialConfig(port=str(sim.link)))
    robot.connect()
    cells, servos = robot._cells(table(steps))
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        robot._upload(cells, servos)
        out.append(time.perf_counter() - t0)
    robot.close()
    return np.array(out)


def measure(delay_ms: float, protocol: Protocol, trials: int) -> tuple[np.ndarray, dict[str, list]]:
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "trace.txt"
        extra = ("--trace", str(trace), "--rx-delay-ms", str(delay_ms))
        sim = Simulator(simulator_binary(), Path(tmp) / "tty", extra).start()
        try:
            uploads = upload_times(sim, protocol.steps, 10)
            return uploads, {mode: run_mode(sim, trace, mode, protocol, trials) for mode in ("play", "stream")}
        finally:
            sim.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--period", type=float, default=0.025)
    parser.add_argument("--delays", default="0,30", help="comma-separated max rx delays in ms")
    args = parser.parse_args()
    protocol = Protocol(steps=args.steps, step_period_s=args.period, cycles=1, rest_s=0.0)
    chunks = len(table_chunks(np.rint(table(args.steps).angles).astype(int)))
    print(f"{args.steps} x 6 table ({chunks} table_rows messages); {args.steps} steps x {args.period * 1e3:g} ms, "
          f"{args.trials} trials per mode; times from the simulator's servo trace\n")
    print(f"{'link':16}{'upload med/max ms':>19}  {'mode':8}{'interval sd ms':>15}{'interval max ms':>16}"
          f"{'p99 late ms':>12}{'end drift ms':>13}")
    for delay in (float(d) for d in args.delays.split(",")):
        uploads, rows = measure(delay, protocol, args.trials)
        link = "pty" if delay == 0 else f"pty+0-{delay:g}ms rx"
        up = f"{np.median(uploads) * 1e3:.1f}/{uploads.max() * 1e3:.1f}"
        for mode, results in rows.items():
            for r in results:
                print(f"{link:16}{up:>19}  {mode:8}{r['interval_sd_ms']:>15.3f}{r['interval_max_ms']:>16.3f}"
                      f"{r['p99_lateness_ms']:>12.3f}{r['drift_end_ms']:>13.3f}")


if __name__ == "__main__":
    main()
