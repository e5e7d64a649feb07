"""The closed loop computed directly, without ROS: the reference for the nodes.

The plant node and the controller nodes perform exactly these operations, in
this order, so a recorded run must equal `simulate()` to the last bit.
"""

from collections.abc import Callable
from dataclasses import dataclass

from .dynamics import make_integrator
from .perturbations import Disturbance, SensorNoise
from .timebase import TimeGrid

ForceLaw = Callable[[float, float, float], float]  # force(t, x, v)


@dataclass
class Trajectory:
    t: list
    x: list
    v: list
    force: list


def simulate(force_law: ForceLaw, grid: TimeGrid, mu: float, x0: float = 1.0, v0: float = 0.0,
             integrator: str = 'rk4', rtol: float = 1e-6, atol: float = 1e-10,
             noise: SensorNoise | None = None,
             disturbance: Disturbance | None = None) -> Trajectory:
    """True states and commanded forces at every step of `grid` under `force_law(t, x, v)`,
    which sees the state through `noise` (a SensorNoise); `disturbance` adds to the force."""
    step = make_integrator(integrator, mu, rtol, atol).step
    measure = noise.measure if noise else lambda x, v: (x, v)
    dt = grid.dt
    traj = Trajectory([], [], [], [])
    x, v = x0, v0
    for k in range(grid.n_steps + 1):
        t = grid.t(k)
        force = force_law(t, *measure(x, v))
        traj.t.append(t)
        traj.x.append(x)
        traj.v.append(v)
        traj.force.append(force)
        if k < grid.n_steps:
            applied = force + disturbance.force(t, dt) if disturbance else force
            x, v = step(x, v, applied, dt)
    return traj
