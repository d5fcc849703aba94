"""A gait named ``osc``, like the built-in oscillatory gait."""

from dataclasses import dataclass

import numpy as np

from gaitlab import Gait, Parameter, hookimpl


class OtherOsc(Gait):
    name = "osc"

    @dataclass
    class Config:
        pass

    @property
    def parameters(self):
        return (Parameter("amplitude", 0.0, 90.0),)

    @property
    def joints(self):
        return ("left.1",)

    def table(self, physical, steps):
        return np.full((steps, 1), 90.0 + physical[0] * 0.0)


@hookimpl
def gaitlab_gaits():
    return [OtherOsc]
