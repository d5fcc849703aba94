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

import pluggy

PROJECT = "gaitlab"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

# ----------------------------------------------------------------------------- registration


@hookspec
def gaitlab_gaits() -> list[type]:
    """Return gait classes (subclasses of :class:`gaitlab.Gait`): policy -> joint table."""


@hookspec
def gaitlab_optimisers() -> list[type]:
    """Return optimiser classes (subclasses of :class:`gaitlab.Optimiser`): ask/tell in [0,1]^d."""


@hookspec
def gaitlab_fitnesses() -> list[type]:
    """Return fitness classes (subclasses of :class:`gaitlab.Fitness`): telemetry -> score."""


@hookspec
def gaitlab_robots() -> list[type]:
    """Return robot classes (subclasses of :class:`gaitlab.Robot`): joint table -> telemetry."""
