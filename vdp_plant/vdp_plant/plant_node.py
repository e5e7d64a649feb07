"""The plant node: integrates the forced van der Pol oscillator, in lockstep or on the
wall clock.

It is the clock master.  In lockstep, for k = 0..N it publishes /clock and the state at
t_k, waits for the command stamped t_k, and advances one step holding that force.  A
command with any other stamp is ignored, so no step is skipped or repeated.  On the wall
clock (`clock: wall`) it never waits: after the same handshake it integrates a step every
dt / real_time_factor of wall time, holding the newest command that has arrived, and
records how late each command came on /vdp/timing (timing.py).  See protocol.py for the
handshake before step 0 and for resends.
"""

import math
import os
import time

from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import String

from .dynamics import INTEGRATORS, STATE_BOUND, diverged, make_integrator
from .handover import Handover, parse_standby, parse_switches
from .perturbations import Perturbations, check_perturbation_plugins, perturbation_settings
from .plant_clocks import STRATEGIES
from .protocol import (
    FAILED_ACK_TIMEOUT_S,
    LATCHED_QOS,
    PROGRESS_PERIOD_S,
    PROGRESS_QOS,
    STEP_QOS,
    LoopNode,
    RCLError,
    json_message,
    main_for,
    message_type,
    parse_json_message,
    stamp_from_ns,
    state_message,
    write_state,
)
from .run_info import RunStatus
from .timebase import seconds, time_grid
from .timing import timing_line
from .topics import (
    CLOCK,
    COMMAND,
    DESIRED,
    PLANT_NODE,
    RECORDER_PROGRESS,
    RUN_INFO,
    RUN_STATUS,
    STATE,
    TRUE_STATE,
    stamp_ns,
)
from .validation import check, finite_number, one_of


class EndsRunOnFailedPublish:
    """Around every step message the plant sends, first or resent, its timing too: a failed
    publish (a writer's history is full: a reader has stopped) ends the run with why, not
    the plant with a traceback (a resend to a hung recorder did, on a clean clone).  A
    class, not contextlib's generator: it is entered twice a tick, at up to 5 kHz."""

    def __init__(self, plant):
        self.plant = plant

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if kind is None or not issubclass(kind, RCLError):
            return False
        if not self.plant.status:
            self.plant.end_run('failed', self.plant.publish_failure(error))
        return True


class PlantNode(LoopNode):
    role = 'plant'

    def __init__(self, **node_options):
        super().__init__(PLANT_NODE, **node_options)
        x0, v0, integrator, rtol, atol = self.declare_loop()
        self.declare_timeouts()
        self.handover = Handover(self.parameter(
            'active_controller', '', "name of the controller node that commands the plant; ''"
            ': whichever answers.  Settable at run time (ros2 param set, vdp switch): the change '
            'takes effect at the next step', read_only=False), parse_switches(self.parameter(
                'switch_at', '', "scheduled switches 'T:NODE;T:NODE', e.g. '20:fb_controller'")),
            parse_standby(self.parameter(
                'standby', '', "controllers side by side 'NODE;NODE' that a switch at run time "
                'may hand over to: each must announce itself before step 0')))
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.declare_perturbations()
        self.step = make_integrator(integrator, self.mu, rtol, atol).step
        self.dt = self.grid.dt
        self.clock = STRATEGIES[self.clock_mode](self)  # lockstep or the wall clock
        self.k = 0
        self.compiled_steps = 0  # of the direct backend's compiled loop (compiled_steps.py)
        self.x, self.v = x0, v0
        self.measured = (x0, v0)
        self.pending_force = None
        self.handshake_done = False  # step 0 has been left
        self.controller_announced = False  # a run info of role controller came
        self.desired_at_0 = False  # the desired trajectory for t = 0 came (see on_desired)
        self.recorder_ready = not self.wait_for_recorder
        self.recorder_seen = math.inf  # when the recorder last said it is alive
        self.status = None
        self.failed_publish_guard = EndsRunOnFailedPublish(self)
        self.create_interfaces()
        self.reject_unknown_parameters()
        self.announce(steps=self.grid.n_steps + 1, topics=self.published_topics(),
                      perturbations=self.perturbations.variant())
        self.started = time.monotonic()
        self.last_progress = self.started
        self.watchdog = self.wall_timer(self.resend_period, self.on_watchdog)
        self.publish_step()

    def declare_loop(self):
        """The plant's model, start and time grid; returns (x0, v0, integrator, rtol, atol)."""
        self.mu = check('mu', self.parameter(
            'mu', 1.0, 'van der Pol nonlinearity of the simulated plant (>= 0)'))
        x0 = check('x0', self.parameter('x0', 1.0, 'initial position x(0)'))
        v0 = check('v0', self.parameter('v0', 0.0, "initial velocity x'(0)"))
        self.grid = time_grid(self.parameter('dt', 0.01, 'step of the loop, s'),
                              self.parameter('t_end', 50.0, 'end of the run, s (a multiple of dt)'))
        integrator = one_of('integrator', self.parameter(
            'integrator', 'rk4', f"{' or '.join(INTEGRATORS)}: fixed-step RK4 (Simulink ode4) "
            'or adaptive Dormand-Prince over each held-force step'), INTEGRATORS)
        rtol = finite_number('rtol', self.parameter('rtol', 1e-6, 'dopri5 relative tolerance'),
                             positive=True)
        atol = finite_number('atol', self.parameter('atol', 1e-10, 'dopri5 absolute tolerance'),
                             positive=True)
        self.clock_mode = one_of('clock', self.parameter(
            'clock', 'lockstep', 'lockstep: each step waits for its command; wall: a step every '
            'dt / real_time_factor of wall time, holding the newest command that has arrived'),
            tuple(STRATEGIES))
        self.real_time_factor = check('real_time_factor', self.parameter(
            'real_time_factor', 1.0, 'on the wall clock, simulated seconds per wall second '
            '(10: ten times faster than real time)'))
        self.state_bound = finite_number('state_bound', self.parameter(
            'state_bound', STATE_BOUND, '|x| or |dx/dt| above this ends the run as diverged'),
            positive=True)
        return x0, v0, integrator, rtol, atol

    def declare_timeouts(self):
        self.step_timeout = finite_number('step_timeout', self.parameter(
            'step_timeout', 5.0, 'wall seconds to wait for a command before failing'),
            positive=True)
        self.startup_timeout = finite_number('startup_timeout', self.parameter(
            'startup_timeout', 30.0, 'wall seconds to wait for the peers before step 0'),
            positive=True)
        self.resend_period = finite_number('resend_period', self.parameter(
            'resend_period', 0.05, 'wall seconds after which a state without its command is '
            'sent again (the handshake of step 0, a switch)'), positive=True)
        self.wait_for_recorder = self.parameter(
            'wait_for_recorder', True, "hold step 0 until the recorder's run info arrives")
        self.recorder_timeout = finite_number('recorder_timeout', self.parameter(
            'recorder_timeout', 1.5, "wall seconds without the recorder's heartbeat (every "
            f'{PROGRESS_PERIOD_S:g} s) before failing'), positive=True)

    def declare_perturbations(self):
        """A parameter for every setting of every perturbation (perturbations/), and the
        run's chain of them."""
        check_perturbation_plugins()
        self.perturbations = Perturbations.from_settings({
            setting.name: self.parameter(setting.name, setting.default, setting.description)
            for setting in perturbation_settings()})

    def published_topics(self):
        """The step topics beyond the loop's own that this plant publishes, announced in
        its run info for the recorder: the true state where the controller sees anything
        else, the timing on the wall clock."""
        measured = [TRUE_STATE] if self.perturbations.changes_measurement else []
        return measured + list(self.clock.topics)

    def create_interfaces(self):
        """Publishers, subscriptions and the messages written in place each step."""
        self.clock_pub = self.create_publisher(message_type(CLOCK), CLOCK, STEP_QOS)
        self.state_pub = self.create_publisher(message_type(STATE), STATE, STEP_QOS)
        self.true_state_pub = self.create_publisher(
            message_type(TRUE_STATE), TRUE_STATE, STEP_QOS) \
            if self.perturbations.changes_measurement else None
        self.status_pub = self.create_publisher(String, RUN_STATUS, LATCHED_QOS)
        self.create_subscription(message_type(COMMAND), COMMAND, self.on_command, STEP_QOS)
        self.latched_subscription(String, RUN_INFO, self.on_run_info)
        # During the handshake only: whether the controller sends /vdp/desired, so that a
        # run that cannot start names the real cause (the recorder waits for step 0 of it).
        self.desired_sub = self.create_subscription(
            message_type(DESIRED), DESIRED, self.on_desired, STEP_QOS)
        self.create_subscription(message_type(RECORDER_PROGRESS), RECORDER_PROGRESS,
                                 self.on_recorder_progress, PROGRESS_QOS)
        self.clock_msg = message_type(CLOCK)()
        self.state_msg = state_message()
        self.true_state_msg = state_message(effort=False)
        # (publisher, message) of each step topic, in the order sent, written in place.
        true_state = [(self.true_state_pub, self.true_state_msg)] if self.true_state_pub else []
        self.outgoing = [(self.clock_pub, self.clock_msg), *true_state,
                         (self.state_pub, self.state_msg)]
        self.clock.create_interfaces()

    def on_set_parameters(self, parameters):
        """Accept a new active controller, one that has announced itself; it takes effect
        at the next step boundary.  Any other name is refused through the service's result."""
        for parameter in parameters:
            if parameter.name == 'active_controller':
                refusal = self.handover.refusal(parameter.value)
                if refusal:
                    return SetParametersResult(successful=False, reason=refusal)
                self.handover.request(parameter.value)
        return SetParametersResult(successful=True)

    def publish_step(self, resend=False):
        if not resend:  # a resent state carries the same noise sample
            self.next_state()
        self.publish_state()

    def next_state(self):
        """Write step k's messages: the clock, the true state and the measured state, which
        names the controller that is to answer it."""
        ns = self.grid.stamp_ns(self.k)
        t = seconds(ns)
        self.measured = self.perturbations.measure(t, self.x, self.v)
        # A step boundary: a requested or scheduled switch takes effect now (a str, into
        # the slot: the property would check its type every step).
        self.state_msg._header._frame_id = self.handover.at_step(t)
        stamp = stamp_from_ns(ns, self.clock_msg._clock)
        if self.true_state_pub:
            write_state(self.true_state_msg, stamp, self.x, self.v)
        write_state(self.state_msg, stamp, *self.measured)

    def publish_state(self):
        """Send step k's messages (again, for a resend)."""
        for publisher, message in self.outgoing:
            publisher.publish(message)
        self.clock.published(self.k)

    def on_command(self, msg):
        if not self.status:
            self.clock.on_command(msg)

    def try_leave_handshake(self):
        """The command for t_0 is in: leave step 0 if every peer is ready too."""
        if self.peers_ready():
            self.leave_handshake()

    def peers_ready(self):
        """The recorder, and every controller a switch will hand over to, have announced
        themselves: step 0 may be left."""
        return self.recorder_ready and not self.handover.awaited

    def on_run_info(self, msg):
        info = parse_json_message(msg)
        if not info:
            return
        if info.get('role') == 'recorder':
            self.recorder_ready = True
            self.recorder_seen = time.monotonic()
        if info.get('role') == 'controller':
            self.controller_announced = True
            self.handover.announced(info.get('node', ''))
        if not self.handshake_done and self.pending_force is not None and not self.status \
                and self.peers_ready():
            self.leave_handshake()

    def on_desired(self, msg):
        if stamp_ns(msg.header.stamp) == self.grid.stamp_ns(0):
            self.desired_at_0 = True

    def startup_gaps(self):
        """What a run that never left step 0 waited for, the real cause first: what the
        controller did not send (docs/protocol.md), then the recorder, which announces
        itself only once it holds step 0 of every recorded topic and the peers' run info."""
        unsent = [what for what, sent in (
            ('no command for t=0', self.pending_force is not None),
            ('no run info with role controller', self.controller_announced),
            ('no /vdp/desired for t=0', self.desired_at_0)) if not sent]
        gaps = [f"controller ({', '.join(unsent)})"] if unsent else []
        if not self.recorder_ready:
            gaps.append('recorder (no run info)')
        return gaps + [f'{node} (no run info)' for node in sorted(self.handover.awaited)]

    def on_recorder_progress(self, msg):
        self.recorder_seen = time.monotonic()

    def leave_handshake(self):
        """Every peer is there and the command for t_0 has come: the loop starts."""
        self.handshake_done = True
        self.loop_started = self.last_progress = time.monotonic()
        self.destroy_subscription(self.desired_sub)
        self.desired_sub = None
        self.clock.start()

    def advance(self, force):
        if not self.integrate(force):
            return
        with self.failed_publish_guard:
            self.publish_step()

    def failure_reason(self, what: str, else_why: str = '') -> str:
        """The reason of a run that fails at step k for `what`.  On a fast loop a hung
        recorder's unacknowledged samples fill a writer's history before recorder_timeout:
        the plant's own (its publish fails) or the controller's (the controller fails, and
        its command never comes).  Either way a heartbeat two periods late names the
        recorder, as its watchdog would have; else `else_why` follows `what`."""
        silent = time.monotonic() - self.recorder_seen
        if self.recorder_ready and silent > 2 * PROGRESS_PERIOD_S:
            what = f'the recorder stopped answering: no heartbeat from it for {silent:.2g} s, ' \
                f'and {what}'
        else:
            what += else_why
        return f'{what}; last step done: {self.k - 1}'

    def publish_failure(self, error) -> str:
        """Why publishing a step failed."""
        return self.failure_reason(
            f'publishing step {self.k} failed ({error})', ': a reader of the state stopped '
            'acknowledging (the recorder, a standby controller or a reader of your own)')

    def stalled_step(self) -> str:
        """Why step k has had no command for step_timeout."""
        return self.failure_reason(f'no command from the controller for step {self.k} '
                                   f't={self.grid.t(self.k):.6g} within {self.step_timeout:g} s')

    def integrate(self, force) -> bool:
        """Hold `force` over step k to the state k+1; False once the run has ended there
        (k was the last step, or the state diverged)."""
        if self.k == self.grid.n_steps:
            self.end_run('finished')
            return False
        t = self.grid.t(self.k)
        actuated = self.perturbations.actuate(t, self.dt, force)
        x, v = self.step(self.x, self.v, self.perturbations.load(t, self.dt, actuated), self.dt)
        self.state_msg._effort[0] = actuated  # of the step to the next state (its slot)
        if diverged(x, v, self.state_bound):
            t = self.grid.t(self.k + 1)
            self.end_run('diverged', f'diverged at t={t:.6g}: x={x!r}, dx/dt={v!r} '
                         f'(state_bound {self.state_bound:g})')
            return False
        self.k += 1
        self.x, self.v = x, v
        return True

    def on_watchdog(self):
        self.take_latched()
        if self.status:
            return
        now = time.monotonic()
        if not self.handshake_done:  # step 0 is never left half-done
            if now - self.started > self.startup_timeout:
                self.end_run('failed', f"no peers after {self.startup_timeout:g} s: missing "
                             f"{' and '.join(self.startup_gaps())}")
            else:
                with self.failed_publish_guard:  # state 0 until every peer has it
                    self.publish_step(resend=True)
        elif self.recorder_ready and now - self.recorder_seen > self.recorder_timeout:
            # A hung recorder blocks the loop once the history of the samples it does not
            # acknowledge is full (about 2 s here): its heartbeat must come sooner.
            self.end_run('failed', f'the recorder stopped answering: no heartbeat from it for '
                         f'{self.recorder_timeout:g} s; last step done: {self.k - 1}')
        elif now - self.last_progress > self.step_timeout:
            self.end_run('failed', self.stalled_step())
        elif now - self.last_progress > self.resend_period and self.clock.resends_stalled_steps:
            # A stalled step (a controller just switched to may not have had it): again.
            with self.failed_publish_guard:
                self.publish_step(resend=True)

    def end_run(self, state, reason=''):
        """Announce the end of the run, let every reader get it, then stop."""
        self.status = state
        self.watchdog.cancel()
        timing, commands = self.clock.finish()
        status = RunStatus(state, self.k + 1, self.grid.t(self.k), reason, commands)
        if state == 'finished':
            loop_s = time.monotonic() - self.loop_started
            compiled = {'compiled_steps': self.compiled_steps} if self.compiled_steps else {}
            self.publish_stats(loop_wall_s=loop_s, steps=self.k + 1, clock=self.clock_mode,
                               rt_priority=os.sched_getparam(0).sched_priority, **timing,
                               **compiled)
        self.status_pub.publish(json_message(status.to_dict()))
        if state == 'finished':
            self.finish(0, f'finished: {self.k + 1} states, t_end={self.grid.t(self.k):g}, '
                        f'{self.grid.n_steps / loop_s:.0f} steps/s from step 0'
                        + (f'; {timing_line(timing)}' if timing else ''))
        else:
            # A peer that stopped answering never acknowledges: do not wait long for it.
            self.finish(1, f'{state} with {self.k} steps done: {reason}',
                        ack_timeout=FAILED_ACK_TIMEOUT_S)

    def close(self):
        if not self.status:
            self.get_logger().warning(
                f'stopped before the end of the run: {self.k} steps done')


main = main_for(PlantNode)
