"""Random search: the baseline every optimiser must beat. Uniform in the unit cube, seeded."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.contracts import Optimiser
from gaitlab.hookspecs import hookimpl


class RandomSearch(Optimiser):
    """Each ask is an independent uniform draw from [0,1]^d; tells change nothing."""

    name = "random"

    @dataclass
    class Config:
        pass

    def ask(self) -> np.ndarray:
        return self.random_policy()

    def _tell(self, policy: np.ndarray, value: float) -> None:
        pass


@hookimpl
def gaitlab_optimisers():
    return [RandomSearch]
