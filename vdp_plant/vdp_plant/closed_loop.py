"""The closed loop computed directly, without ROS: the reference for the nodes.

The plant node and the controller nodes perform exactly these operations, in
this order, so a recorded run must equal `simulate()` to the last bit.
"""

from collections.abc import Callable
from dataclasses import dataclass

from .actuator import Actuator
from .dynamics import make_integrator
from .perturbations import Disturbance, Perturbations, SensorNoise
from .timebase import TimeGrid

ForceLaw = Callable[[float, float, float], float]  # force(t, x, v)


@dataclass
class Trajectory:
    t: list
    x: list
    v: list
    force: list  # commanded at each state
    applied: list  # what the actuator applied over the step from each state (not the last)


def simulate(force_law: ForceLaw, grid: TimeGrid, mu: float, x0: float = 1.0, v0: float = 0.0,
             integrator: str = 'rk4', rtol: float = 1e-6, atol: float = 1e-10,
             noise: SensorNoise | None = None,
             disturbance: Disturbance | None = None,
             actuator: Actuator | None = None,
             perturbations: Perturbations | None = None) -> Trajectory:
    """True states and commanded forces at every step of `grid` under `force_law(t, x, v)`.
    `perturbations` is the run's chain, as the plant node builds it from its parameters
    (`Perturbations.from_settings`); or, one by one, `force_law` sees the state through
    `noise`, the `actuator` delays and limits the commands, and `disturbance` adds to what
    it applies."""
    if perturbations is None:
        perturbations = Perturbations([noise, *(actuator.stages if actuator else ()),
                                       disturbance])
    step = make_integrator(integrator, mu, rtol, atol).step
    dt = grid.dt
    traj = Trajectory([], [], [], [], [])
    x, v = x0, v0
    for k in range(grid.n_steps + 1):
        t = grid.t(k)
        force = force_law(t, *perturbations.measure(t, x, v))
        traj.t.append(t)
        traj.x.append(x)
        traj.v.append(v)
        traj.force.append(force)
        if k < grid.n_steps:
            applied = perturbations.actuate(t, dt, force)
            traj.applied.append(applied)
            x, v = step(x, v, perturbations.load(t, dt, applied), dt)
    return traj
