"""Random search: the baseline every optimiser must beat. Uniform in the unit cube, seeded."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.contracts import Optimiser
from gaitlab.hookspecs import hookimpl


@dataclass
class RandomConfig:
    """Random search has no settings."""


class RandomSearch(Optimiser[RandomConfig]):
    """Each ask is an independent uniform draw from [0,1]^d; tells change nothing."""

    name = "random"

    def ask(self) -> np.ndarray:
        return self.random_policy()

    def _tell(self, policy: np.ndarray, value: float) -> None:
        pass


@hookimpl
def gaitlab_optimisers() -> list[type[Optimiser[Any]]]:
    return [RandomSearch]
