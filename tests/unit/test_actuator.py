"""The actuator (delay in whole steps, force limit) against its definition, in the direct
loop and on a recorded command sequence, and its one-line refusals."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from vdp_controllers.laws import make_control_law, peak_feedforward_force, resolve_gains
from vdp_plant.actuator import Actuator, applied_forces
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.timebase import time_grid


def test_the_delay_holds_zero_then_the_command_of_d_steps_before():
    actuator = Actuator(delay_steps=2)
    assert [actuator.apply(c) for c in (1.0, 2.0, 3.0, 4.0)] == [0.0, 0.0, 1.0, 2.0]
    assert actuator.pending() == [3.0, 4.0]


def test_the_limit_clips_what_acts_and_what_is_pending():
    actuator = Actuator(delay_steps=1, force_limit=2.5)
    assert [actuator.apply(c) for c in (-9.0, 1.0, 7.0)] == [0.0, -2.5, 1.0]
    assert actuator.pending() == [2.5]
    assert Actuator().ideal and not Actuator(force_limit=1.0).ideal


@pytest.mark.parametrize('delay, limit', [(0, 0.0), (3, 0.0), (0, 4.0), (2, 4.0), (700, 1.0)])
def test_applied_forces_is_the_actuator_on_a_whole_sequence(delay, limit):
    commands = np.random.default_rng(0).normal(scale=5.0, size=500)
    actuator = Actuator(delay, limit)
    assert_array_equal(applied_forces(commands, delay, limit),
                       [actuator.apply(c) for c in commands])


def test_the_direct_loop_applies_the_delayed_clipped_command():
    gains = resolve_gains('cooper2017', 1.0)
    law = make_control_law('c', 5.0, 1.0, gains)
    limit = 20.0  # C's transient needs up to ~68 N
    traj = simulate(law, time_grid(0.01, 5.0), 1.0, actuator=Actuator(2, limit))
    ideal = simulate(make_control_law('c', 5.0, 1.0, gains), time_grid(0.01, 5.0), 1.0)
    assert_array_equal(traj.applied, applied_forces(traj.force, 2, limit)[:-1])
    assert traj.applied[:2] == [0.0, 0.0] and max(map(abs, traj.applied)) == limit
    assert ideal.applied == ideal.force[:-1]  # the ideal actuator passes every command
    assert traj.x != ideal.x


def test_the_peak_feedforward_force_is_computed_from_x_d_alone():
    # F_ff = x_d'' - mu (1 - x_d^2) x_d' + x_d = -mu L cos t (1 - L^2 sin^2 t) on x_d = L sin t
    t = np.linspace(0.0, 2.0 * np.pi, 400_001)
    for mu, lam in ((1.0, 1.0), (10.0, 5.0), (1.0, 9.0)):
        want = np.max(np.abs(mu * lam * np.cos(t) * (1.0 - lam ** 2 * np.sin(t) ** 2)))
        assert peak_feedforward_force(mu, lam) == pytest.approx(want, rel=1e-5)


@pytest.mark.parametrize('delay, limit, message', [
    (1.5, 0.0, r"delay_steps: must be a whole number >= 0, got 1\.5"),
    (-1, 0.0, 'delay_steps: must be a whole number >= 0, got -1'),
    ('two', 0.0, "delay_steps: must be a finite number, got 'two'"),
    (0, -3.0, 'force_limit: must be >= 0, got -3.0'),
    (0, float('nan'), 'force_limit: must be a finite number, got nan')])
def test_bad_values_are_refused_in_one_line(delay, limit, message):
    with pytest.raises(ParameterError, match=f'^{message}$'):
        Actuator(delay, limit)
