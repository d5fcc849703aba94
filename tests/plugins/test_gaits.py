"""The interpolated (section 7.1) and oscillatory (section 7.2) gaits, checked row by row."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.checks import check_gait
from gaitlab.errors import ConfigError
from gaitlab.plugins.gaits.interpolated import Interp3, Interp4
from gaitlab.plugins.gaits.oscillatory import Oscillatory
from gaitlab.settings import check_config

RNG = np.random.default_rng(42)


def interp(**changes):
    return Interp3(dataclasses.replace(Interp3.Config(), **changes))


def osc(**changes):
    return Oscillatory(dataclasses.replace(Oscillatory.Config(), **changes))


# ----------------------------------------------------------------------------- interpolated


def test_interp_names_parameters_and_joints():
    gait = Interp3()
    assert gait.dimension == 9 and Interp4().dimension == 12
    assert [p.name for p in gait.parameters[:4]] == ["step1.joint1", "step1.joint2", "step1.joint3", "step2.joint1"]
    assert all((p.low, p.high, p.unit, p.period) == (0.0, 180.0, "deg", None) for p in gait.parameters)
    assert gait.joints == ("left.1", "left.2", "left.3", "right.1", "right.2", "right.3")
    assert gait.render(RNG.random(9), 200).angles.shape == (200, 6)


def test_interp4_only_changes_the_default_number_of_key_frames():
    assert (Interp3.Config().steps, Interp4.Config().steps) == (3, 4)
    assert np.array_equal(Interp4(dataclasses.replace(Interp4.Config(), steps=3)).render(np.full(9, 0.3), 12).angles,
                          Interp3().render(np.full(9, 0.3), 12).angles)


def test_key_frames_sit_on_their_rows_and_midpoints_interpolate():
    policy = RNG.random(9)
    frames = 180.0 * policy.reshape(3, 3)  # unit cube -> 0..180 degrees
    left = interp(legs=1).render(policy, 6).angles
    np.testing.assert_allclose(left[[0, 2, 4]], frames)
    np.testing.assert_allclose(left[1], (frames[0] + frames[1]) / 2)
    np.testing.assert_allclose(left[3], (frames[1] + frames[2]) / 2)
    np.testing.assert_allclose(left[5], (frames[2] + frames[0]) / 2)  # cyclic: the last runs back to the first


def test_interpolation_is_linear_between_key_frames():
    policy = RNG.random(6)
    frames = 180.0 * policy.reshape(2, 3)
    angles = interp(legs=1, steps=2).render(policy, 8).angles
    np.testing.assert_allclose(angles[1], 0.75 * frames[0] + 0.25 * frames[1])
    np.testing.assert_allclose(angles[3], 0.25 * frames[0] + 0.75 * frames[1])


def test_right_leg_lags_by_the_phase_offset():
    policy = RNG.random(9)
    angles = Interp3().render(policy, 200).angles
    left, right = angles[:, :3], angles[:, 3:]
    np.testing.assert_allclose(right, np.roll(left, 100, axis=0))
    quarter = interp(phase_offset=0.25).render(policy, 200).angles
    np.testing.assert_allclose(quarter[:, 3:], np.roll(quarter[:, :3], 50, axis=0))
    assert not np.allclose(right, left)


def test_held_key_frames_are_cycled_in_turn_for_the_crawler():
    gait = interp(steps=5, joints_per_leg=2, legs=1, interpolate=False)  # section 4: 5 pairs of angles
    assert gait.joints == ("leg.1", "leg.2") and gait.dimension == 10
    policy = RNG.random(10)
    frames = 180.0 * policy.reshape(5, 2)
    np.testing.assert_allclose(gait.render(policy, 10).angles, np.repeat(frames, 2, axis=0))
    rows = gait.render(policy, 7).angles  # key frame k holds from row ceil(7k/5)
    np.testing.assert_allclose(rows, frames[[0, 0, 1, 2, 2, 3, 4]])


def test_servo_range_sets_the_parameter_range():
    gait = interp(low_deg=30.0, high_deg=150.0)
    assert {(p.low, p.high) for p in gait.parameters} == {(30.0, 150.0)}
    angles = gait.render(np.ones(9), 10).angles
    np.testing.assert_allclose(angles, 150.0)
    with pytest.raises(ConfigError, match="gait.low_deg=150.0 must be below gait.high_deg=30.0"):
        interp(low_deg=150.0, high_deg=30.0)


def test_interp_settings_are_range_checked():
    with pytest.raises(ConfigError, match="steps=1 is out of range"):
        check_config(dataclasses.replace(Interp3.Config(), steps=1), "gait")
    with pytest.raises(ConfigError, match="legs=3 is not allowed"):
        check_config(dataclasses.replace(Interp3.Config(), legs=3), "gait")


# ----------------------------------------------------------------------------- oscillatory


def test_osc_parameters_alternate_amplitude_and_circular_phase():
    gait = Oscillatory()
    assert [p.name for p in gait.parameters] == ["joint1.amplitude", "joint1.phase", "joint2.amplitude",
                                                 "joint2.phase", "joint3.amplitude", "joint3.phase"]
    assert [(p.low, p.high, p.period) for p in gait.parameters[:2]] == [(0.0, 90.0, None), (0.0, 180.0, 360.0)]
    assert gait.space.periods == (None, 2.0, None, 2.0, None, 2.0)  # 360 deg over a 180 deg range


def test_osc_matches_the_formula():
    policy = RNG.random(6)
    amplitude, phase = 90.0 * policy[0::2], 180.0 * policy[1::2]
    angles = Oscillatory().render(policy, 200).angles
    t = np.arange(200)[:, None] / 200
    expected = 90.0 + amplitude * np.sin(2 * np.pi * t + np.radians(phase))
    np.testing.assert_allclose(angles[:, :3], expected)
    np.testing.assert_allclose(angles[:, 3:], np.roll(expected, 100, axis=0))  # half a cycle behind


def test_osc_centres_are_per_joint_and_angles_are_clipped():
    gait = osc(centre_deg=[150.0, 90.0, 30.0], legs=1)
    assert gait.joints == ("leg.1", "leg.2", "leg.3")
    angles = gait.render(np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.5]), 40).angles  # A = 90, 0, 90
    np.testing.assert_allclose(angles[:, 1], 90.0)
    assert angles[:, 0].max() == 180.0 and angles[:, 2].min() == 0.0
    t = np.arange(40) / 40
    np.testing.assert_allclose(angles[:, 0], np.clip(150.0 + 90.0 * np.sin(2 * np.pi * t), 0.0, 180.0))
    assert angles.shape == (40, 3)


def test_osc_ranges_are_configurable():
    gait = osc(amplitude_high_deg=45.0, phase_low_deg=-180.0, phase_high_deg=180.0)
    assert (gait.parameters[0].high, gait.parameters[1].low, gait.parameters[1].high) == (45.0, -180.0, 180.0)
    assert gait.space.periods[1] == 1.0  # the whole circle


def test_osc_needs_one_centre_per_joint():
    with pytest.raises(ConfigError, match="gait.centre_deg has 3 entries but gait.joints_per_leg=2"):
        osc(joints_per_leg=2)
    assert osc(joints_per_leg=2, centre_deg=[80.0, 100.0]).dimension == 4


# ----------------------------------------------------------------------------- contract, over configs


@pytest.mark.parametrize("gait", [
    interp(steps=5, joints_per_leg=2, legs=1, interpolate=False), interp(steps=2, phase_offset=0.3),
    Interp4(), interp(low_deg=20.0, high_deg=160.0), osc(legs=1), osc(centre_deg=[170.0, 10.0, 90.0]),
    osc(joints_per_leg=1, centre_deg=[90.0], phase_offset=0.1),
], ids=["crawler", "interp2-offset", "interp4", "narrow", "osc-one-leg", "osc-clipped", "osc-one-joint"])
def test_gait_configs_conform(gait):
    check_gait(gait)
