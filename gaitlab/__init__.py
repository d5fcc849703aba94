"""gaitlab: learn a robot's gait on the robot itself.

Public names for plugin authors: the four base classes, the data they exchange, ``hookimpl``
and ``setting`` (a dataclass field with a checked range).
"""

from gaitlab.contracts import (
    Fitness,
    Gait,
    JointTable,
    Optimiser,
    Parameter,
    Protocol,
    Recommendation,
    Robot,
    Score,
    SearchSpace,
    Signal,
    Telemetry,
)
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting

__version__ = "0.1.0"

__all__ = [
    "Fitness", "Gait", "JointTable", "Optimiser", "Parameter", "Protocol", "Recommendation",
    "Robot", "Score", "SearchSpace", "Signal", "Telemetry", "hookimpl", "setting", "__version__",
]
