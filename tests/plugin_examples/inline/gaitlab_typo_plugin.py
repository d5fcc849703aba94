"""A plugin module whose hook name has a typo (gaitlab_gait instead of gaitlab_gaits)."""

from gaitlab import hookimpl


@hookimpl
def gaitlab_gait():
    return []
