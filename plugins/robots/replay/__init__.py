"""The replay robot ``robot=replay``: answers trials from a recorded run, without a robot.

    gaitlab robot=replay robot.log=outputs/DATE/TIME/trials.mcap [fitness.alpha=0.2] [optimiser=bayes]

The log is read with :func:`gaitlab.recording.read_record`: JSON data only, nothing in it is
imported or executed. A damaged or cut-off log gives the trials before the damage (with a
warning); a file that is not a gaitlab record is a one-line error.

How a trial is answered. The robot sees only the joint table, as a real robot does, and
compares it (played ``protocol.cycles`` times) with the commands logged for each trial:

- *logged*: the table is the one logged for this trial number (within ``robot.match_deg``);
  the logged telemetry is returned. With the optimiser, seed and protocol of the original
  run every trial is answered this way, so the run's decisions are reproduced exactly, and a
  different fitness (``fitness.alpha=0.2``) re-scores the same recorded trials.
- *repeat*: the table was logged for other trial numbers; one of those measurements is
  returned, chosen by (seed, trial index), so repeated policies show their recorded noise.
- *nearest* (the surrogate, for a table never tried): the telemetry of the logged trial whose
  table is nearest (root mean square over every commanded angle, degrees).

What the surrogate can tell: how optimisers rank at equal budgets on the real robot's own
measurements, as long as they ask near where the log went (the distance is in
``info["replay"]["distance_deg"]``). What it cannot: the fitness of anything far from the log;
its landscape is flat between logged trials, so an optimiser that climbs gradients sees
plateaus, and one that asks far from the log is scored by a neighbour that is not like it.
Compare optimisers on logs that cover the space (e.g. random search runs) and report the
share of *nearest* answers with the result.
"""

from __future__ import annotations

from typing import Any

from gaitlab.contracts import Robot
from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.robots.replay.robot import ReplayConfig, ReplayRobot

__all__ = ["ReplayConfig", "ReplayRobot", "gaitlab_robots"]


@hookimpl
def gaitlab_robots() -> list[type[Robot[Any]]]:
    """The replay robot."""
    return [ReplayRobot]
