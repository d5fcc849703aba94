"""Experiment presets: `experiment=NAME` bundles choices and overrides."""
