"""gaitlab: learn a robot's gait on the robot itself.

Public names for plugin authors: the four base classes, the data they exchange, ``hookimpl``
and ``setting`` (a dataclass field with a checked range).

They are imported when first used (PEP 562), not when the package is: the ``gaitlab`` command's
module imports this package before its ``main()`` runs, and NumPy (which the contracts need)
takes a second to import on a loaded machine; a Ctrl-C in that second would end in a
traceback instead of main()'s one line.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

#: where each public name lives
_HOMES = {**{name: "gaitlab.contracts" for name in (
    "Fitness", "Gait", "JointTable", "Optimiser", "Parameter", "Protocol", "Recommendation", "Robot", "Score",
    "SearchSpace", "Signal", "Telemetry")}, "hookimpl": "gaitlab.hookspecs", "setting": "gaitlab.settings"}

__all__ = [
    "Fitness", "Gait", "JointTable", "Optimiser", "Parameter", "Protocol", "Recommendation",
    "Robot", "Score", "SearchSpace", "Signal", "Telemetry", "hookimpl", "setting", "__version__",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'gaitlab' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value   # looked up once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
