# @package _global_
# The seed report's section 9.1 comparison in simulation: hill climbing, genetic and Bayesian
# optimisation x the interpolated 3- and 4-step and the oscillatory gaits, on flat smooth ground
# with the caster fitted, 100 trials a run, 10 seeds a cell (90 runs), jobs in parallel on the
# local cores. Run it with `gaitlab -m experiment=flat_surface`, draw it with
# `gaitlab report multirun/DATE/TIME`. Command-line sweeps (seed='range(3)') replace these.
defaults:
  - override /robot: pymunk
  - override /fitness: encoder
  - override /hydra/launcher: joblib

robot:
  ground: flat
  caster: true
budget: 100
live: false

hydra:
  sweeper:
    params:
      optimiser: hillclimb,genetic,bayes
      gait: interp3,interp4,osc
      seed: range(10)
