# @package _global_
# The seed report's first experiment (section 4): a single-legged crawler with a 2-joint leg,
# a gait of 5 pairs of joint angles cycled in turn (no interpolation), fitness = distance
# travelled over 5 cycles, and hill climbing as Algorithm 1 (one random start, 10 variations
# a generation, N(theta, 0.1)). 60 generations, enough to see the plateau of Figure 3.
defaults:
  - override /gait: interp
  - override /optimiser: hillclimb
  - override /fitness: distance
  - override /robot: pymunk

gait:
  steps: 5
  joints_per_leg: 2
  legs: 1
  interpolate: false
optimiser:
  random_starts: 1
  population: 10
  sigma: 0.1
robot:
  model: crawler
protocol:
  cycles: 5
budget: 601
# the crawler has no leg model of the platform (Robot.motion()), so a map of it places gaits
# by the wheel descriptors, not by their feet
repertoire:
  descriptors: wheels
