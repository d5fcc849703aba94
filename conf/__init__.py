"""Hydra configs shipped with gaitlab (searched as pkg://gaitlab.conf)."""
