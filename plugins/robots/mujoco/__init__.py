"""The built-in 3D simulator robot ``robot=mujoco``: the seed report's platform in MuJoCo.

(model description: see the end of this work)
"""

from gaitlab.hookspecs import hookimpl
from gaitlab.plugins.robots.mujoco.robot import MujocoRobot

__all__ = ["MujocoRobot", "gaitlab_robots"]


@hookimpl
def gaitlab_robots() -> list[type]:
    """The 3D simulator robot."""
    return [MujocoRobot]
