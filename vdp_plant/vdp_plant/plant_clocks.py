"""How the plant node meets time: two strategies over one plant (plant_node.py).

Lockstep: each step waits for its command, the one stamped t_k; a state that stays
unanswered is resent.  Wall clock: after the same handshake the plant steps every
dt / real_time_factor of wall time, holding the newest command that has arrived, never
waiting and resending nothing, and records how each step went on /vdp/timing (timing.py).
The strategy names are timing.CLOCKS, the `clock` parameter's values.
"""

import math
import time

from .protocol import STEP_QOS, RCLError, message_type, stamp_from_ns
from .timing import TIMING_FIELDS, WallClockTiming
from .topics import TIMING, stamp_ns

_PLACEHOLDER = (0.0, math.nan, 0.0, 0.0)  # the timing stamped t_0: step 0 on every topic


class LockstepClock:
    name = 'lockstep'
    topics = ()  # the step topics it adds
    resends_stalled_steps = True

    def __init__(self, plant):
        self.plant = plant

    def create_interfaces(self):
        """Publishers of what it adds to a step."""

    def published(self, k):
        """State k is out."""

    def on_command(self, msg):
        plant = self.plant
        if stamp_ns(msg.header.stamp) != plant.grid.stamp_ns(plant.k):
            return  # a resent or stale command: only the one for t_k counts
        force = msg.wrench.force.x
        if not plant.handshake_done:
            # The first command for t_0 counts, as for every step and as the recorder keeps
            # it: a command resent during the handshake must not replace it.
            if plant.pending_force is None:
                plant.pending_force = force
            plant.try_leave_handshake()
            return
        plant.last_progress = time.monotonic()
        plant.advance(force)

    def start(self):
        """Step 0 is left: its command acts (on the direct backend, in the loop that its
        transport computes)."""
        plant = self.plant
        if plant.transport is None:
            plant.advance(plant.pending_force)
        elif plant.integrate(plant.pending_force):
            plant.transport.compute_lockstep(plant)  # from state 1 on

    def finish(self) -> tuple[dict, int | None]:
        """(the timing summary, the number of commands that came; None: every one)."""
        return {}, None


class WallClock:
    name = 'wall'
    topics = (TIMING,)
    resends_stalled_steps = False

    def __init__(self, plant):
        self.plant = plant
        self.tick_period = plant.dt / plant.real_time_factor
        self.timing = WallClockTiming()  # the step timings
        self.held_force = None  # the force of the newest command held

    def create_interfaces(self):
        self.timing_pub = self.plant.create_publisher(message_type(TIMING), TIMING, STEP_QOS)
        self.timing_msg = message_type(TIMING)(name=list(TIMING_FIELDS),
                                               position=[0.0] * len(TIMING_FIELDS))

    def published(self, k):
        self.timing.published(k, time.monotonic())
        if k == 0:  # the handshake's placeholder: every recorded topic has step 0
            self.publish_timing(0, _PLACEHOLDER)

    def publish_timing(self, k, values):
        stamp_from_ns(self.plant.grid.stamp_ns(k), self.timing_msg.header.stamp)
        for i, value in enumerate(values):
            self.timing_msg.position[i] = value
        self.timing_pub.publish(self.timing_msg)

    def report_timing(self, final=False):
        """Publish the timing of every step whose command has arrived or never will."""
        for k, values in self.timing.settled(final):
            self.publish_timing(k, values)

    def on_command(self, msg):
        """Hold the newest command; the ticks apply it.  The first one, for t_0, ends the
        handshake like in lockstep."""
        plant = self.plant
        now = time.monotonic()
        step, off_grid = divmod(stamp_ns(msg.header.stamp), plant.grid.dt_ns)
        if off_grid or not self.timing.arrived(step, now):
            return  # off the grid, a second copy or an older command
        self.held_force = msg.wrench.force.x
        plant.last_progress = now
        if not plant.handshake_done:
            plant.pending_force = self.held_force  # the first command for t_0: held from now
            plant.try_leave_handshake()
        else:
            with plant.failed_publish_guard:
                self.report_timing()

    def start(self):
        self.plant.wall_timer(self.tick_period, self.on_tick)

    def on_tick(self):
        """Step k now, with whatever command is held."""
        plant = self.plant
        if plant.status:
            return
        lag = time.monotonic() - plant.loop_started - (plant.k + 1) * self.tick_period
        if plant.k < plant.grid.n_steps:  # else the last state's command has had its period
            self.timing.tick(plant.k, lag)
        plant.advance(self.held_force)
        if not plant.status:
            with plant.failed_publish_guard:
                self.report_timing()

    def finish(self) -> tuple[dict, int | None]:
        try:
            self.report_timing(final=True)
        except RCLError:
            if self.plant.status == 'finished':
                raise
            # A failed run, most likely as a reader stopped: it takes no more messages;
            # the summary below still counts every step.
        # The commands after the last one to arrive never came.
        return self.timing.summary(self.tick_period), self.timing.held + 1


# By the `clock` parameter's value; timing.CLOCKS, without rclpy, names them for the
# command line and the sweeps (tests/unit/test_timing.py holds the two the same).
STRATEGIES = {strategy.name: strategy for strategy in (LockstepClock, WallClock)}
