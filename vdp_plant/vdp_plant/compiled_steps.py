"""The direct backend's lockstep steps, computed by compiled twins (compiled.py).

Where a run is the loop of the paper's study (RK4, at most sensor noise, one built-in law
answering every state, no switch), the steps between two of the computed loop's own
(computed_steps.py: the first of a run and of each block of rows, and the last) are
computed here a block at a time: the twins of the plant's RK4 step and divergence check
and of the controller's law and desired trajectory, with the noise samples the plant's
generator gives next.  The rows are those the nodes' messages would give, in the same
blocks, so the bag is the same, message for message (tests/ros/test_compiled_steps.py);
the nodes are then left as those steps leave them.

The controller's compute_s does not count these steps: its law is not timed apart in the
compiled loop (it costs ~50 ns a step there).  The plant's run stats say how many steps
were computed so (`compiled_steps`).
"""

from functools import cache

import numpy as np

from .dynamics import RK4, diverged, rk4_step, vdp_acceleration
from .perturbations.noise import SensorNoise
from .timebase import NS_PER_S, seconds
from .topics import CLOCK, COMMAND, DESIRED, STATE, TRUE_STATE, split_ns

# The row widths (sec, nanosec, numbers) of each step topic's layout this loop writes.
WIDTHS = {CLOCK: 2, TRUE_STATE: 4, STATE: 5, DESIRED: 5, COMMAND: 8}


@cache
def plant_twins():
    """(rk4_step, diverged, seconds, split_ns) compiled."""
    from .compiled import twins
    made = twins(rk4_step, vdp_acceleration, diverged, seconds, split_ns)
    return made['rk4_step'], made['diverged'], made['seconds'], made['split_ns']


@cache
def kernel(answer):
    """The compiled steps of the law `answer(t, x, v, params) -> (force, (xd, vd, ad))`,
    a twin: made once a process for each law."""
    import numba
    rk4, is_diverged, to_seconds, split = plant_twins()

    # Written out field by field, one statement each: numba compiles this in 0.4 s, and
    # in 4.6 s with a conditional tuple and a slice assignment.
    @numba.njit
    def steps(k, n_steps, dt_ns, x, v, effort, mu, bound, noise, noisy, params, wrench,
              clock, true, state, desired, command):
        """From step k, up to len(clock) steps short of the last, as PlantNode.next_state,
        ControllerNode.answer and PlantNode.integrate compute them, their rows written;
        stops before a step whose state would diverge.  (steps done, x, v, effort)."""
        dt = to_seconds(dt_ns)
        done = 0
        while done < clock.shape[0] and k < n_steps:
            ns = k * dt_ns
            t = to_seconds(ns)
            xm, vm = x, v
            if noisy:
                xm = x + noise[done, 0]
                vm = v + noise[done, 1]
            force, point = answer(t, xm, vm, params)
            x_next, v_next = rk4(x, v, force, mu, dt)
            if is_diverged(x_next, v_next, bound):
                break
            sec, nanosec = split(ns)
            clock[done, 0] = true[done, 0] = state[done, 0] = desired[done, 0] = sec
            clock[done, 1] = true[done, 1] = state[done, 1] = desired[done, 1] = nanosec
            command[done, 0], command[done, 1] = sec, nanosec
            true[done, 2], true[done, 3] = x, v
            state[done, 2], state[done, 3], state[done, 4] = xm, vm, effort
            desired[done, 2], desired[done, 3], desired[done, 4] = point[0], point[1], point[2]
            command[done, 2] = force
            for field in range(5):
                command[done, 3 + field] = wrench[field]
            x, v, effort = x_next, v_next, force
            k += 1
            done += 1
        return done, x, v, effort
    return steps


class CompiledSteps:
    """The compiled steps of one run: its plant, its one controller, their recorded rows."""

    def __init__(self, plant, controller, topics, answer, params, noise):
        self.plant, self.controller, self.topics = plant, controller, topics
        self.steps = kernel(answer)
        self.params, self.noise = np.array(params, dtype=np.float64), noise
        self.mu = plant.step.__self__.mu
        wrench = controller.command_msg._wrench
        self.wrench = np.array([wrench._force._y, wrench._force._z, wrench._torque._x,
                                wrench._torque._y, wrench._torque._z])

    @classmethod
    def of(cls, plant, controller, topics) -> 'CompiledSteps | None':
        """The compiled steps of the run, or None where it is not the loop they compute:
        another integrator, perturbation or law, a switch, a controller that waits or
        ends early, a recorded topic or layout they do not write."""
        answer = controller.compiled_answer()
        items = plant.perturbations.items
        if answer is None or not isinstance(getattr(plant.step, '__self__', None), RK4) or \
                any(type(item) is not SensorNoise for item in items) or \
                plant.handover.schedule or plant.handover.requested is not None:
            return None
        for topic, rows in topics.items():
            if WIDTHS.get(topic) is None or len(rows.starts) != 1 or \
                    rows.starts[0][2] != WIDTHS[topic]:
                return None
        return cls(plant, controller, topics, *answer, items[0] if items else None)

    def run(self, room: int) -> int:
        """Compute up to `room` steps from the plant's present one (its state not yet
        written), their rows added to the topics; how many were done."""
        if room <= 0:
            return 0
        plant, controller = self.plant, self.controller
        noise = self.noise.upcoming(room) if self.noise is not None else np.zeros((room, 2))
        out = {topic: np.empty((room, width)) for topic, width in WIDTHS.items()}
        done, x, v, effort = self.steps(
            plant.k, plant.grid.n_steps, plant.grid.dt_ns, plant.x, plant.v,
            plant.state_msg._effort[0], self.mu, plant.state_bound, noise,
            self.noise is not None, self.params, self.wrench, out[CLOCK], out[TRUE_STATE],
            out[STATE], out[DESIRED], out[COMMAND])
        if done == 0:
            return 0
        for topic, rows in self.topics.items():
            rows.add_table(out[topic][:done])
        if self.noise is not None:
            self.noise.skip(done)
        last = out[COMMAND][done - 1]
        plant.x, plant.v, plant.k = x, v, plant.k + done
        plant.state_msg._effort[0] = effort
        plant.compiled_steps += done
        controller.last_ns = int(last[0]) * NS_PER_S + int(last[1])
        controller.steps += done
        controller.command_msg._wrench._force._x = float(last[2])
        return done
