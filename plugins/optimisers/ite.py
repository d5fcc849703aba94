"""Intelligent Trial and Error (Cully, Clune, Tarapore and Mouret, Nature 2015): M-BOA on a map.

The map (``gaitlab repertoire``, :mod:`gaitlab.repertoire`) holds one elite per behaviour cell
with its fitness in simulation. On the robot, M-BOA (map-based Bayesian optimisation) looks for
the elite that works best *here*:

- a Gaussian process over the map's descriptor space (each descriptor scaled onto [0, 1] by the
  map's grid), Matern 5/2 kernel of length scale ``length_scale`` (0.4 in the paper, 0.2 here), unit
  signal variance and noise variance ``noise``: by default the trial-to-trial spread the map
  itself measured (each elite scored in several worlds), never below the paper's 0.001, since a
  GP that believes trials are exact chases a lucky one and sinks its neighbours for an unlucky one;
- its prior mean is the map's simulated fitness, so the GP learns only the residual: how far
  reality is from the simulator, which spreads to the elites of similar behaviour;
- fitness is in normalised units (divided by the map's best fitness), so the paper's settings
  keep their meaning whatever the fitness's scale;
- each ask is the elite maximising the upper confidence bound ``mu + kappa sigma``;
- it stops (:meth:`Optimiser.stop`) once a tried elite is expected to reach ``stop_fraction``
  (0.9) of the best the model expects anywhere on the map, ``mu + stop_kappa sigma`` at its best:
  the paper's stopping rule when ``stop_kappa=0``, judged on the model's estimate of the tried
  elite rather than its one noisy trial;
- it recommends the tried elite the model expects most of (its trials pooled with its
  neighbours'), not the luckiest single trial;
- beyond the paper, a factor on the whole map (``scale_sd``) is part of the residual's kernel:
  a robot that runs the map's best gait at half its simulated value is expected to run the
  others slower too, so the model keeps the map's ranking until trials say otherwise.

The paper's settings are ``kappa=0.05 scale_sd=0 stop_kappa=0 length_scale=0.4``. The defaults
(0.3, 1, 0.3, 0.2) were chosen on worlds and maps the adaptation benchmark does not use
(benchmarks/ite_model.py; the length scale with benchmarks/ite_offline.py; docs/adaptation.md). The paper's 0.4 spans two cells of its grid (5 per
dimension, in 6 dimensions); a map by feet has 8 cells per dimension in 3, and where a new floor
reorders the map's gaits a shorter reach lets one bad trial condemn fewer of its neighbours.

The run's gait must be the map's gait with the same parameters and settings, and its fitness the
plugin the map was scored with (its settings may differ); a one-line error otherwise. docs/adaptation.md shows the commands.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.contracts import Optimiser, Recommendation, SearchSpace
from gaitlab.errors import ConfigError, GaitlabError
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting


@dataclass
class IteConfig:
    repertoire: str = setting("", path=True, help="the map: a `gaitlab repertoire` run folder or its repertoire.mcap")
    kappa: float = setting(0.3, low=0.0, high=100.0, help="UCB exploration weight (normalised fitness units)")
    length_scale: float = setting(0.2, low=1e-3, high=100.0,
                                  help="Matern 5/2 length scale in the unit descriptor space (the paper: 0.4)")
    noise: float = setting(0.0, low=0.0, high=10.0,
                           help="observation noise variance (normalised fitness units); 0: the spread of the map's "
                                "elites over its worlds, at least 0.001")
    stop_fraction: float = setting(0.9, low=0.0, high=10.0,
                                   help="stop once a tried elite is expected to reach this fraction of the best "
                                        "the model expects on the map (0: never stop early)")
    stop_kappa: float = setting(0.3, low=0.0, high=100.0,
                                help="the stopping rule's best expected is mean + stop_kappa sd: how much of what the "
                                     "model does not know yet keeps it trying (0: the paper's rule, the mean alone)")
    scale_sd: float = setting(1.0, low=0.0, high=100.0,
                              help="prior sd of a factor on the whole map's fitness (1 on average): how much the "
                                   "robot's scale may differ from the simulator's (0: the map's scale is trusted)")
    batches: int = setting(0, low=0, high=10_000_000,
                           help="adapt from the map's first N batches (0: all; a run on a map still being built "
                                "or cut off records how many it read, so its resume and replay read the same)")


class IteOptimiser(Optimiser[IteConfig]):
    """M-BOA over a behaviour-performance map: each ask is one of the map's elites."""

    name = "ite"
    stop_off = {"stop_fraction": 0}

    def __init__(self, space: SearchSpace, config: IteConfig | None = None, seed: int = 0):
        super().__init__(space, config, seed)
        self.map = _load_map(self.config.repertoire, space, self.config.batches)
        self.points = self.map.normalised_descriptors()
        best = float(np.max(self.map.fitness))
        self.scale = best if best > 0 else 1.0  # the paper's units: the map's best gait is 1
        self.prior = self.map.fitness / self.scale
        self.noise = self.config.noise or map_noise(self.map.worlds / self.scale)
        self.tried: list[int] = []      # the elite of each tell
        self.residuals: list[float] = []
        self._asked: int | None = None

    @classmethod
    def pinned(cls, config: IteConfig) -> dict[str, Any]:
        """A map that is not finished grows when it is resumed: the run records how many of its
        batches it adapts from, or its resume and replay would ask elites it never saw."""
        if config.batches or not config.repertoire:
            return {}
        from gaitlab.repertoire.load import whole_batches

        try:
            count = whole_batches(config.repertoire)
        except GaitlabError:   # no map there: building the optimiser says so in its own words
            return {}
        return {"batches": count} if count else {}

    def scored_with(self) -> str:
        return str(self.map.fitness_name)

    def scored_under(self) -> dict[str, Any] | None:
        return dict(self.map.protocol) or None

    @classmethod
    def conformance_config(cls) -> IteConfig | None:
        """ite needs a map of the checked gait, which only ``gaitlab repertoire`` makes; tests/test_repertoire.py
        checks it on one."""
        return None

    # ------------------------------------------------------------------ ask / tell

    def ask(self) -> np.ndarray:
        mean, sd = self.posterior()
        self._asked = int(np.argmax(mean + self.config.kappa * sd))
        policy: np.ndarray = self.map.policies[self._asked].copy()
        return policy

    def _tell(self, policy: np.ndarray, value: float) -> None:
        elite = self._elite_of(policy)
        self.tried.append(elite)
        self.residuals.append(value / self.scale - self.prior[elite])

    def _elite_of(self, policy: np.ndarray) -> int:
        """The elite a told policy is (the one just asked, checked), else the nearest one."""
        if self._asked is not None and np.allclose(self.map.policies[self._asked], policy, rtol=0.0, atol=1e-9):
            return self._asked
        return int(np.argmin(np.sum((self.map.policies - policy) ** 2, axis=1)))

    def stop(self) -> str:
        """The paper's rule: a tried elite is expected to reach ``stop_fraction`` of the best the
        model expects anywhere."""
        if not self.tried or self.config.stop_fraction <= 0:
            return ""
        mean, sd = self.posterior()
        reached = float(np.max(mean[self.tried]))
        expected = float(np.max(mean + self.config.stop_kappa * sd))
        if reached < self.config.stop_fraction * expected:
            return ""
        return (f"a tried gait is expected to reach {reached * self.scale:.4g}, at least "
                f"{self.config.stop_fraction:g} of the best the model expects on the map ({expected * self.scale:.4g})")

    def recommend(self) -> Recommendation:
        """The tried elite with the highest posterior mean: its own trials and its neighbours' pooled."""
        if not self.tried:
            return super().recommend()   # the base class's one-line error
        mean, _ = self.posterior()
        tried = np.array(sorted(set(self.tried)))
        pick = int(tried[np.argmax(mean[tried])])
        return Recommendation(self.map.policies[pick].copy(), float(mean[pick] * self.scale),
                              "the tried gait the model expects most of")

    # ------------------------------------------------------------------ the model

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and sd of the normalised fitness at every elite (prior: the map's fitness)."""
        if not self.tried:
            return self.prior.copy(), np.sqrt(self._prior_variance())
        seen = np.asarray(self.tried)
        gram = self._covariance(seen, seen) + self.noise * np.eye(len(seen))
        cross = self._covariance(np.arange(len(self.prior)), seen)
        factor = np.linalg.cholesky(gram)
        alpha = np.linalg.solve(factor.T, np.linalg.solve(factor, np.asarray(self.residuals)))
        mean = self.prior + cross @ alpha
        v = np.linalg.solve(factor, cross.T)
        variance = np.clip(self._prior_variance() - np.sum(v * v, axis=0), 0.0, None)
        return mean, np.sqrt(variance)

    def _covariance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The residual's prior covariance between elites ``a`` and ``b``: the Matern kernel over
        behaviour plus a factor on the whole map (``scale_sd``: the residual of elite i is
        (factor - 1) * prior_i). The factor is what one trial says of every elite at once: that this
        robot runs the whole map slower or faster than the simulator, not only the gaits that
        behave like the one tried."""
        covariance = matern52(self.points[a], self.points[b], self.config.length_scale)
        covariance += self.config.scale_sd ** 2 * np.outer(self.prior[a], self.prior[b])
        return covariance

    def _prior_variance(self) -> np.ndarray:
        variance: np.ndarray = 1.0 + self.config.scale_sd ** 2 * self.prior ** 2
        return variance


def map_noise(worlds: np.ndarray, floor: float = 0.001) -> float:
    """The variance of one trial about its elite's mean, from the map's per-world values
    (normalised): pooled over the elites, at least ``floor`` (the paper's noise)."""
    if worlds.ndim != 2 or worlds.shape[1] < 2:
        return floor
    spread = float(np.mean(np.var(worlds, axis=1, ddof=1)))
    return max(floor, spread) if np.isfinite(spread) else floor


def matern52(a: np.ndarray, b: np.ndarray, length_scale: float) -> np.ndarray:
    """The Matern 5/2 kernel (unit variance) between the rows of ``a`` and of ``b``."""
    r = np.sqrt(np.maximum(np.sum((a[:, None, :] - b[None, :, :]) ** 2, axis=2), 0.0)) / length_scale
    s = np.sqrt(5.0) * r
    kernel: np.ndarray = (1.0 + s + s * s / 3.0) * np.exp(-s)
    return kernel


def _load_map(path: str, space: SearchSpace, batches: int = 0) -> Any:
    """The map at ``path``, checked against the run's gait (its parameter names, in order)."""
    if not path:
        raise ConfigError("optimiser=ite needs a map: set optimiser.repertoire=PATH to the run folder of "
                          "`gaitlab repertoire` (docs/adaptation.md)")
    from gaitlab.repertoire import load

    found = load(path, batches)
    names = tuple(p["name"] for p in found.parameters)
    if names != tuple(space.names):
        raise ConfigError(f"optimiser.repertoire={path} maps gait {found.gait!r} with parameters {', '.join(names)}, "
                          f"but this run's gait has {', '.join(space.names)}; choose gait={found.gait} with the "
                          f"map's settings, or build a map for this gait with `gaitlab repertoire`")
    differs = _different_setting(found, space)
    if differs:
        raise ConfigError(f"optimiser.repertoire={path} maps gait {found.gait!r} with {differs}; run with the map's "
                          f"gait settings, or build a map for these with `gaitlab repertoire`")
    return found


def _different_setting(found: Any, space: SearchSpace) -> str:
    """The first way the run's gait differs from the map's ('' when it does not, or is not known)."""
    if space.gait and space.gait != found.gait:
        return f"the same parameters, but this run's gait is {space.gait!r}"
    if not space.settings:
        return ""
    ours = json.loads(space.settings)
    for key, value in sorted(found.gait_config.items()):
        if key != "name" and key in ours and ours[key] != value:
            return f"gait.{key}={value}, but this run has gait.{key}={ours[key]}"
    return ""


@hookimpl
def gaitlab_optimisers() -> list[type[Optimiser[Any]]]:
    return [IteOptimiser]
