"""Multi-term fitness: the encoder fitness less penalties for pitch, roll, dragging and effort.

    f = (c1 + c2) - alpha |c1 - c2|
        - pitch_weight * rms(pitch) - roll_weight * rms(roll)         degrees
        - drag_weight * share of samples with the nose down past drag_pitch_deg
        - effort_weight * mean |step change of the commanded angles|  degrees per step
        - jerk_weight * mean |second difference of the commanded angles|

Report 9.2.1: without the caster the robot learnt to drag its front, which the pure encoder
count cannot punish; the IMU can. Pitch and roll come from the IMU's accelerometer (the
``imu`` signal: gravity's direction, ``atan2(ax, az)`` and ``atan2(ay, az)``) when the
telemetry has it, else from a simulator's recorded pose (pitch only). Without either, those
terms are 0 and ``attitude_measured`` is 0. Every term is recorded, so a run can be re-scored
offline with other weights (``robot=replay``). All weights 0 is the encoder fitness.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.contracts import Fitness, Score, Telemetry
from gaitlab.hookspecs import hookimpl
from gaitlab.settings import setting


@dataclass
class MultiTermConfig:
    alpha: float = setting(0.05, low=0.0, high=100.0, help="weight of the left/right asymmetry penalty")
    pitch_weight: float = setting(5.0, low=0.0, high=1e6, help="penalty per degree of RMS pitch")
    roll_weight: float = setting(5.0, low=0.0, high=1e6, help="penalty per degree of RMS roll")
    drag_weight: float = setting(500.0, low=0.0, high=1e9, help="penalty for dragging the nose the whole trial")
    drag_pitch_deg: float = setting(5.0, low=0.0, high=90.0, help="nose-down pitch that counts as dragging the front")
    effort_weight: float = setting(0.0, low=0.0, high=1e6, help="penalty per degree per step of commanded motion")
    jerk_weight: float = setting(0.0, low=0.0, high=1e6, help="penalty per degree per step^2 of commanded jerk")


class MultiTerm(Fitness[MultiTermConfig]):
    """Far and straight (the encoder fitness), level, not dragging, and economical."""

    name = "multiterm"

    @property
    def unit(self) -> str:
        return "encoder pulses, less penalties"

    def score(self, telemetry: Telemetry) -> Score:
        c = self.config
        c1, c2 = telemetry.final_counts
        pitch, roll, measured = attitude(telemetry)
        terms = {"c1": float(c1), "c2": float(c2), "distance": float(c1 + c2),
                 "asymmetry_penalty": float(c.alpha * abs(c1 - c2)),
                 "pitch_rms_deg": _rms(pitch), "roll_rms_deg": _rms(roll),
                 "drag_share": float(np.mean(pitch < -c.drag_pitch_deg)) if len(pitch) else 0.0,
                 "effort_deg": _mean_abs(np.diff(telemetry.command_deg, axis=0)),
                 "jerk_deg": _mean_abs(np.diff(telemetry.command_deg, n=2, axis=0)),
                 "attitude_measured": float(measured)}
        penalties = (terms["asymmetry_penalty"] + c.pitch_weight * terms["pitch_rms_deg"]
                     + c.roll_weight * terms["roll_rms_deg"] + c.drag_weight * terms["drag_share"]
                     + c.effort_weight * terms["effort_deg"] + c.jerk_weight * terms["jerk_deg"])
        return Score(float(terms["distance"] - penalties), terms)


def attitude(telemetry: Telemetry) -> tuple[np.ndarray, np.ndarray, bool]:
    """Pitch and roll (degrees, nose up positive) from the IMU, else the recorded pose's pitch."""
    imu = telemetry.signals.get("imu")
    if imu is not None and {"ax_mg", "ay_mg", "az_mg"} <= set(imu.columns) and len(imu.values):
        v = np.asarray(imu.values, dtype=float)
        ax, ay, az = (v[:, imu.columns.index(k)] for k in ("ax_mg", "ay_mg", "az_mg"))
        return np.degrees(np.arctan2(ax, az)), np.degrees(np.arctan2(ay, az)), True
    pose = telemetry.signals.get("pose")
    if pose is not None and "pitch_deg" in pose.columns and len(pose.values):
        pitch = np.asarray(pose.values, dtype=float)[:, pose.columns.index("pitch_deg")]
        return pitch, np.zeros(0), True
    return np.zeros(0), np.zeros(0), False


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else 0.0


def _mean_abs(values: np.ndarray) -> float:
    return float(np.mean(np.abs(values))) if values.size else 0.0


@hookimpl
def gaitlab_fitnesses() -> list[type[Fitness[Any]]]:
    return [MultiTerm]
