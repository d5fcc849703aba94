"""The one hookspec module: how a distribution adds plugins to gaitlab.

A distribution declares an entry point in the ``gaitlab`` group pointing at a module that
implements one or more of these hooks. Each hook returns plugin *classes*; every class has a
unique ``name`` within its kind and a ``Config`` dataclass. gaitlab's own built-ins register
exactly this way.

    # pyproject.toml
    [project.entry-points.gaitlab]
    mygait = "mypackage.gaits"

    # mypackage/gaits.py
    from gaitlab import hookimpl, Gait

    @hookimpl
    def gaitlab_gaits():
        return [MyGait]
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:
    from gaitlab.contracts import Fitness, Gait, Optimiser, Robot

PROJECT = "gaitlab"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

# ----------------------------------------------------------------------------- registration
# A hookspec's body never runs: pluggy reads its signature and calls the plugins' implementations.


@hookspec
def gaitlab_gaits() -> list[type[Gait[Any]]]:
    """Return gait classes (subclasses of :class:`gaitlab.Gait`): policy -> joint table."""
    raise NotImplementedError


@hookspec
def gaitlab_optimisers() -> list[type[Optimiser[Any]]]:
    """Return optimiser classes (subclasses of :class:`gaitlab.Optimiser`): ask/tell in [0,1]^d."""
    raise NotImplementedError


@hookspec
def gaitlab_fitnesses() -> list[type[Fitness[Any]]]:
    """Return fitness classes (subclasses of :class:`gaitlab.Fitness`): telemetry -> score."""
    raise NotImplementedError


@hookspec
def gaitlab_robots() -> list[type[Robot[Any]]]:
    """Return robot classes (subclasses of :class:`gaitlab.Robot`): joint table -> telemetry."""
    raise NotImplementedError
