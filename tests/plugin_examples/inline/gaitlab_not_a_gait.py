"""A plugin module that registers something that is not a Gait subclass."""

from gaitlab import hookimpl


class NotAGait:
    name = "fake"


@hookimpl
def gaitlab_gaits():
    return [NotAGait]
