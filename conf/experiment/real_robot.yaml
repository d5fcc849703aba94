# @package _global_
# A run on the real robot (docs/real-robot.md): the serial robot with the operator console, the
# exploit detector on, the incumbent re-tested at the end (3 policies x 3 runs), and a time budget.
# gaitlab experiment=real_robot robot.port=/dev/rfcomm0
defaults:
  - override /robot: serial
  - override /fitness: encoder

operator: "on"
retest:
  top: 3
  repeats: 3
budget: 100
budget_minutes: 60
