"""How fast the simulators run: simulated seconds per wall second for a full trial.

A full trial is the default protocol's 15 s gait (200 steps x 0.025 s x 3 cycles) followed by
the runner's 3 s rest, 18 s in all, timed on one core. A simulator simulates the trial's
settling (``robot.settle_s``) and its gait, not the rest: every trial puts the robot down afresh,
so a rest's physics would never be seen (``simulated s``; ``physics x real time`` is the
simulated seconds over the best CPU time, the engine's own speed on this model). Each row times a few trials of a walking
two-leg table (one stride a table: joint 1 swings +-60 degrees, joint 2 lifts in quadrature;
trials differ only in their noise): the median wall and CPU time, and the best CPU time, which
is the row's speed on a quiet core (the machine is shared: other work slows the median and, on
shared caches, even the CPU time). ``x real time`` is from the median wall time, ``x real time,
best`` from the best CPU time. The rows take turns, trial by trial, so other work slows every row
alike; the load average is printed. ``robot=mujoco`` rows also give the share of the time spent
inside MuJoCo's stepping (the rest is placing the robot and the telemetry); ``--profile`` then
shows where MuJoCo's own time goes (its timers: collision, constraint solver, kinematics).

    python benchmarks/sim_speed.py [--trials N] [--engines pymunk mujoco] [--profile]
    python benchmarks/sim_speed.py --realism [--random N]   # how the model walks (see below)
    python benchmarks/sim_speed.py --crawler                 # report Figure 3 check (~2 min)
    python benchmarks/sim_speed.py --lawn                    # the mujoco lawn on finer and coarser grids

``--realism`` prints what the model does with hand-made and random gaits: distance and encoder
fitness ``(c1 + c2) - 0.05 |c1 - c2|`` of walking gaits, one leg, grass, no caster, the spread
of a gait's fitness over 20 trials, the fitness distribution of N random ``interp4`` and ``osc``
policies, and the wheel-spin exploit. ``--crawler`` runs report Algorithm 1 (one random start,
10 N(theta, 0.1) variations a generation, 60 generations) on the crawler for 4 seeds.
``--lawn`` shows what the ``robot=mujoco`` lawn's grid step changes in the ground a tyre meets:
the heights' and the facets' spread, and the height and slope of a 53 mm tyre's centre rolled
along the lawn (its envelope of the surface interpolated between the grid's points), the mean
of 3 lawns per step.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from gaitlab.contracts import JointTable, Protocol
from gaitlab.plugins.robots.pymunk import PymunkRobot
from gaitlab.plugins.robots.pymunk.reference import walk_table

CASES = [  # (engine, model, ground, noise)
    ("pymunk", "platform", "flat", False), ("pymunk", "platform", "flat", True),
    ("pymunk", "platform", "grass", False), ("pymunk", "platform", "grass", True),
    ("pymunk", "crawler", "flat", True),
    ("mujoco", "platform", "flat", False), ("mujoco", "platform", "flat", True),
    ("mujoco", "platform", "grass", False), ("mujoco", "platform", "grass", True),
    ("mujoco", "platform", "slope", True),
]


def table(model: str) -> tuple[JointTable, Protocol]:
    """A sinusoidal table for the model and the protocol it runs under."""
    if model == "crawler":
        pairs = np.array([[150, 90], [120, 60], [90, 90], [120, 120], [150, 120]], float)
        return JointTable(pairs, ("leg.1", "leg.2")), Protocol(steps=5, step_period_s=1.0, cycles=3)
    u = np.arange(200) / 200
    cols = []
    for offset in (0.0, 0.5):
        phase = 2 * np.pi * (u - offset)
        cols += [90 + 60 * np.sin(phase), 90 + 25 * np.cos(phase), np.full_like(u, 120.0)]
    joints = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
    return JointTable(np.stack(cols, axis=1), joints), Protocol()


def make_robot(engine: str, model: str, ground: str, noise: bool):
    """A connected robot of one benchmark row."""
    if engine == "mujoco":
        from gaitlab.plugins.robots.mujoco import MujocoRobot

        robot = MujocoRobot(MujocoRobot.Config(ground=ground, noise=noise), seed=1)
    else:
        robot = PymunkRobot(PymunkRobot.Config(model=model, ground=ground, noise=noise), seed=1)
    robot.connect()
    return robot


def time_trial(robot, model: str, index: int) -> tuple[float, float, float]:
    """Wall and CPU seconds of one trial plus its rest, and the wall seconds inside mj_step (mujoco)."""
    tab, protocol = table(model)
    stepping = _StepTimer(robot)
    w0, c0 = time.perf_counter(), time.process_time()
    robot.run_trial(tab, protocol, index)
    robot.rest(protocol.rest_s)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return wall, cpu, stepping.stop()


class _StepTimer:
    """Times the calls that run MuJoCo's physics for one robot (nothing for other robots): the
    trial's rollout and the settling and resting steps."""

    def __init__(self, robot):
        self.spent, self.originals = 0.0, {}
        if robot.name != "mujoco":
            return
        from gaitlab.plugins.robots.mujoco.world import Placement

        self.placement = Placement
        for name in ("play", "step"):
            self.originals[name] = getattr(Placement, name)
            setattr(Placement, name, self._timed(self.originals[name]))

    def _timed(self, method):
        def timed(*args):
            start = time.perf_counter()
            try:
                return method(*args)
            finally:
                self.spent += time.perf_counter() - start
        return timed

    def stop(self) -> float:
        for name, method in self.originals.items():
            setattr(self.placement, name, method)
        return self.spent


JOINTS = ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
WHEEL_M = 2 * np.pi * 0.053 / 400


def fitness(telemetry) -> float:
    c1, c2 = telemetry.final_counts
    return (c1 + c2) - 0.05 * abs(c1 - c2)


def realism(n_random: int) -> None:
    from gaitlab.registry import Registry

    def trial(table, index=0, seed=7, **settings):
        robot = PymunkRobot(PymunkRobot.Config(**settings), seed=seed)
        robot.connect()
        return robot.run_trial(table, Protocol(), index)

    gaits = {"+-30 deg stride, tibia 90": walk_table(30.0, tibia=90.0), "+-60 deg stride, tibia 120": walk_table(),
             "best hand-made (+-75, tibia 150, femur 80)": walk_table(75.0, 20.0, 150.0, 80.0),
             "+-60 reversed": walk_table(direction=-1.0), "still": JointTable(np.full((200, 6), 90.0), JOINTS)}
    print(f"{'gait (flat, noise on, trial 0)':44} {'dist m':>7} {'c1':>6} {'c2':>6} {'fitness':>8}")
    for name, table in gaits.items():
        tel = trial(table)
        print(f"{name:44} {tel.info['distance_m']:7.2f} {tel.final_counts[0]:6d} {tel.final_counts[1]:6d} {fitness(tel):8.0f}")
    for name, settings in (("+-60: legs=left", {"legs": "left"}), ("+-60: grass", {"ground": "grass"}),
                           ("+-60: caster=false", {"caster": False})):
        tel = trial(walk_table(), **settings)
        pitch = tel.signals["pose"].values[:, 2]
        print(f"{name:44} {tel.info['distance_m']:7.2f} {tel.final_counts[0]:6d} {tel.final_counts[1]:6d} "
              f"{fitness(tel):8.0f}  pitch {pitch.min():.0f}..{pitch.max():.0f} deg")
    for name, table in (("+-60 deg stride", walk_table()), ("best hand-made", walk_table(75.0, 20.0, 150.0, 80.0))):
        for ground in ("flat", "grass"):
            robot = PymunkRobot(PymunkRobot.Config(ground=ground), seed=5)
            robot.connect()
            f = np.array([fitness(robot.run_trial(table, Protocol(), i)) for i in range(20)])
            print(f"20 trials, {name}, {ground}: mean {f.mean():.0f} sd {f.std(ddof=1):.0f} "
                  f"CV {100 * f.std(ddof=1) / f.mean():.1f}%")
    registry = Registry.load()
    robot = PymunkRobot(PymunkRobot.Config(), seed=11)
    robot.connect()
    for name in ("interp4", "osc"):
        gait = registry.get("gait", name).cls()
        rng = np.random.default_rng(0)
        f = np.array([fitness(robot.run_trial(gait.render(rng.random(gait.dimension), 200), Protocol(), i))
                      for i in range(n_random)])
        print(f"{n_random} random {name} (d={gait.dimension}): median {np.median(f):.0f} "
              f"p90 {np.percentile(f, 90):.0f} max {f.max():.0f} min {f.min():.0f}")
    angles = walk_table(75.0).angles.copy()
    for col in (0, 3):
        angles[100:, col:col + 3] = (5.0, 68.0, 125.0)
    for name, table in (("walking (+-60)", walk_table()), ("walk, then press feet back (exploit)", JointTable(angles, JOINTS))):
        tel = trial(table, noise=False)
        moved = [v[-1, 0] - v[0, 0] for v in (tel.signals["pose.left"].values, tel.signals["pose.right"].values)]
        print(f"wheel spin, {name}: counts x wheel - travel = "
              + ", ".join(f"{c * WHEEL_M - m:+.2f} m" for c, m in zip(tel.final_counts, moved)))


def crawler_figure3(generations: int = 60, seeds: int = 4) -> None:
    from gaitlab.registry import Registry

    cls = Registry.load().get("gait", "interp").cls
    gait = cls(cls.Config(steps=5, joints_per_leg=2, legs=1, interpolate=False))
    protocol = Protocol(cycles=5)  # as conf/experiment/crawler.yaml
    shown = (0, 1, 2, 3, 5, 7, 10, 15, 20, 30, 40, 50, generations - 1)
    print("best distance (m) of each generation at generations", *shown)
    for seed in range(seeds):
        robot = PymunkRobot(PymunkRobot.Config(model="crawler"), seed=seed)
        robot.connect()
        rng, index, best = np.random.default_rng(seed), 0, []
        current = rng.random(gait.dimension)
        for _ in range(generations):
            children = [np.clip(current + rng.normal(0.0, 0.1, current.shape), 0.0, 1.0) for _ in range(10)]
            scores = []
            for child in children:
                x = robot.run_trial(gait.render(child, protocol.steps), protocol, index).signals["pose"].values[:, 0]
                scores.append(x[-1] - x[0])
                index += 1
            current, best = children[int(np.argmax(scores))], best + [max(scores)]
        print(f"seed {seed}:", " ".join(f"{best[g]:.2f}" for g in shown))


def lawn_statistics(seeds: int = 3, tyre_m: float = 0.053, sample_m: float = 0.005) -> None:
    """The ground a tyre meets on the mujoco lawn at grid steps of 30, 45 (the model's) and 60 mm."""
    from gaitlab.plugins.robots.mujoco import ground as grounds
    from gaitlab.plugins.robots.pymunk.ground import PRESETS

    print("| grid step mm | height sd mm | facet slope sd | tyre centre sd mm | tyre path slope sd |")
    print("|---:|---:|---:|---:|---:|")
    for cell in (0.03, grounds.CELL_M, 0.06):
        lawns = [grounds.lawn(PRESETS["grass"].roughness_m, np.random.default_rng(seed), cell) for seed in range(seeds)]
        rolled = np.array([_tyre_path(lawn, tyre_m, sample_m) for lawn in lawns])
        facets = np.mean([np.std(np.diff(lawn.heights, axis=1)) / cell for lawn in lawns])
        print(f"| {cell * 1e3:.0f} | {np.mean([lawn.heights.std() for lawn in lawns]) * 1e3:.1f} | {facets:.3f} | "
              f"{rolled[:, 0].mean() * 1e3:.2f} | {rolled[:, 1].mean():.3f} |")


def _tyre_path(lawn, radius: float, step: float) -> tuple[float, float]:
    """Spread of the height and of the slope of a sphere's centre rolled along the lawn's middle."""
    rows, cols = lawn.heights.shape
    xs = np.arange(0.0, (cols - 1) * lawn.cell_m, step)
    ys = (rows // 2) * lawn.cell_m + np.arange(-radius, radius + 1e-9, step)
    surface = _bilinear(lawn.heights, ys / lawn.cell_m, xs / lawn.cell_m)
    k = int(radius / step)
    dx, dy = np.meshgrid(np.arange(-k, k + 1) * step, ys - ys.mean())
    cap = np.sqrt(np.maximum(radius ** 2 - dx ** 2 - dy ** 2, 0.0))
    inside = dx ** 2 + dy ** 2 <= radius ** 2
    centre = np.array([np.max(np.where(inside, surface[:, i - k:i + k + 1] + cap, -1.0))
                       for i in range(k, len(xs) - k)])
    return float(centre.std()), float(np.std(np.diff(centre) / step))


def _bilinear(grid: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``grid`` at fractional (rows x cols) positions."""
    r0 = np.clip(np.floor(rows).astype(int), 0, grid.shape[0] - 2)
    c0 = np.clip(np.floor(cols).astype(int), 0, grid.shape[1] - 2)
    fr, fc = (rows - r0)[:, None], (cols - c0)[None, :]
    top = grid[r0][:, c0] * (1 - fc) + grid[r0][:, c0 + 1] * fc
    bottom = grid[r0 + 1][:, c0] * (1 - fc) + grid[r0 + 1][:, c0 + 1] * fc
    return top * (1 - fr) + bottom * fr


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=7)
    parser.add_argument("--realism", action="store_true", help="walking, landscape, noise and exploit figures")
    parser.add_argument("--random", type=int, default=200, help="random policies per gait for --realism")
    parser.add_argument("--crawler", action="store_true", help="hill-climb the crawler (report Figure 3)")
    parser.add_argument("--lawn", action="store_true", help="the mujoco lawn's ground on finer and coarser grids")
    parser.add_argument("--engines", nargs="+", default=["pymunk", "mujoco"], choices=["pymunk", "mujoco"],
                        help="which simulators' rows to time")
    parser.add_argument("--profile", action="store_true", help="then where MuJoCo's time goes in each mujoco row")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    if args.lawn:
        lawn_statistics()
        return
    if args.realism or args.crawler:
        if args.realism:
            realism(args.random)
        if args.crawler:
            crawler_figure3()
        return
    cases = [case for case in CASES if case[0] in args.engines]
    load_before = os.getloadavg()[0]
    robots = [make_robot(*case) for case in cases]
    times: list[list[tuple[float, float, float]]] = [[] for _ in cases]
    for i in range(args.trials):   # round robin: every row meets the same load
        for k, (case, robot) in enumerate(zip(cases, robots)):
            times[k].append(time_trial(robot, case[1], i))
    print(f"load average before: {load_before:.1f}, after: {os.getloadavg()[0]:.1f} (on {os.cpu_count()} cores)\n")
    print("| engine | model | ground | noise | trial s | simulated s | wall ms | CPU ms | best CPU ms | x real time | "
          "x real time, best | physics x real time, best | in MuJoCo |")
    print("|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for (engine, model, ground, noise), measured, robot in zip(cases, times, robots):
        protocol = table(model)[1]
        trial_s, simulated_s = protocol.trial_s, robot.config.settle_s + protocol.gait_s
        wall, cpu, stepping = (statistics.median(column) for column in zip(*measured))
        best = min(c for _, c, _ in measured)
        share = f"{100 * stepping / wall:.0f}%" if engine == "mujoco" else "-"
        print(f"| {engine} | {model} | {ground} | {'on' if noise else 'off'} | {trial_s:.1f} | {simulated_s:.1f} | "
              f"{wall * 1e3:.1f} | {cpu * 1e3:.1f} | {best * 1e3:.1f} | {trial_s / wall:.0f} | {trial_s / best:.0f} | "
              f"{simulated_s / best:.0f} | {share} |")
    if args.profile:
        print()
        profile([case for case in cases if case[0] == "mujoco"])


def profile(cases: list[tuple[str, str, str, bool]]) -> None:
    """Where MuJoCo's time goes in a trial of each row: the shares of its own timers (a step-by-step
    run of the same commands, which turns the timers on), the contacts and constraint rows a step."""
    import mujoco

    print("| ground | noise | us a step | collision (narrow) | constraint solver | kinematics + inertia | "
          "other | contacts | constraint rows |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    timer = mujoco.mjtTimer
    for _, model, ground, noise in cases:
        robot = make_robot("mujoco", model, ground, noise)
        tab, protocol = table(model)
        placement = robot._place(robot._noise(0))
        model_, data = placement.model, placement.data
        ctrl = robot.platform.ctrl_of(robot._commands(tab, protocol.cycles), tab.joints)
        per_command = round(protocol.step_period_s * robot.config.physics_hz)
        contacts = rows = 0
        for target in np.repeat(ctrl, per_command, axis=0):
            data.ctrl[:] = target
            mujoco.mj_step(model_, data)
            contacts, rows = contacts + data.ncon, rows + data.nefc
        steps = data.timer[timer.mjTIMER_STEP].number
        total = data.timer[timer.mjTIMER_STEP].duration

        def share(*names: str) -> float:
            return 100 * sum(data.timer[getattr(timer, f"mjTIMER_{n}")].duration for n in names) / total

        narrow, solver = share("COL_NARROW"), share("CONSTRAINT")
        kinematics = share("POS_KINEMATICS", "POS_INERTIA")
        print(f"| {ground} | {'on' if noise else 'off'} | {1e6 * total / steps:.1f} | {share('POS_COLLISION'):.0f}% "
              f"({narrow:.0f}%) | {solver:.0f}% | {kinematics:.0f}% | "
              f"{100 - share('POS_COLLISION') - solver - kinematics:.0f}% | {contacts / steps:.1f} | {rows / steps:.0f} |")


if __name__ == "__main__":
    main()
