"""The paper's laws as the direct backend's compiled loop calls them (vdp_plant's
compiled_steps.py): answer(t, x, v, (lam, mu, kp, kd)) -> (force, (xd, xd', xd'')), what
ControllerNode.answer computes into its messages, from the same functions of laws.py
compiled (vdp_plant/compiled.py)."""

from functools import cache

from .laws import (
    combined_force,
    desired_trajectory,
    feedback_force,
    feedforward_force,
    inverse_dynamics_force,
    pd_force,
)


def ff_answer(t, x, v, p):
    return feedforward_force(t, p[0], p[1]), desired_trajectory(t, p[0])


def fb_answer(t, x, v, p):
    return feedback_force(t, x, v, p[0], p[2], p[3]), desired_trajectory(t, p[0])


def c_answer(t, x, v, p):
    return combined_force(t, x, v, p[0], p[1], p[2], p[3]), desired_trajectory(t, p[0])


ANSWERS = {'ff': ff_answer, 'fb': fb_answer, 'c': c_answer}  # one for each of LAWS


@cache
def compiled_answer(law: str):
    """The compiled answer of the law called `law` (one of laws.LAWS)."""
    from vdp_plant.compiled import twins
    return twins(ANSWERS[law], combined_force, desired_trajectory, feedback_force,
                 feedforward_force, inverse_dynamics_force, pd_force)[ANSWERS[law].__name__]
