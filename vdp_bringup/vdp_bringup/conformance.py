"""`vdp check-controller`: a controller (built-in, plugin or external node) put through the
loop's contract (docs/protocol.md), one check at a time, each a pass or fail line.

The first checks talk to the controller alone: a probe node here plays the plant (state 0,
resent, a state for another node, the final status; then, in a session of its own,
silence); the last ones run the whole loop with the launcher (a short run, compared with
the loop computed directly where the law is known here, and a switch to the controller
and back).  The silent session starts with the probe's, and waits out the controller's
plant_timeout beside the probe's session and the loop's runs, each in a ROS domain of
its own."""

import json
import os
import shlex
import subprocess
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from vdp_controllers.laws import LAWS, cooper2017_gains, make_control_law
from vdp_controllers.plugin import law_parameters
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.protocol import (
    LATCHED_QOS,
    STEP_QOS,
    json_message,
    message_type,
    stamp_from_ns,
    state_message,
    write_state,
)
from vdp_plant.run_info import REQUIRED_KEYS, missing_key
from vdp_plant.timebase import time_grid
from vdp_plant.topics import (
    CLOCK,
    COMMAND,
    DESIRED,
    RUN_INFO,
    RUN_STATS,
    RUN_STATUS,
    STATE,
    parse_json,
    stamp_ns,
)
from vdp_plant.validation import one_of

from .analysis.records import read_run
from .controllers import CONTROLLERS, EXTERNAL
from .launcher import RunConfig, run
from .launcher.domains import domain_lease
from .launcher.executables import (
    DDS_PROFILES_VARIABLE,
    controller_ros_args,
    dds_profiles,
    executable,
)
from .launcher.shared_memory import kill_group_and_free
from .launcher.start import run_environment

# For the controller's node to announce itself once it has joined the graph; its process
# may take far longer to get there (imports: PIDOC's 10 s and more beside the loop's runs
# on a loaded machine), and a slow start is not what the check is about.
START_S = 10.0
JOIN_S = 30.0  # for the controller's process to start and its node to join the graph
ANSWER_S = 5.0  # for each answer the probe waits for
# Beyond the node's plant_timeout, for it to end: about 1 s, and the 3-4 s more of a
# teardown that Fast DDS holds up and the node's own bound cuts short (docs/faults.md).
SILENT_EXTRA_S = 7.0
PLANT_TIMEOUT_S = 6.0
# For the silent session's node to answer state 0: it did so in the probe's session, but
# this one starts beside the loop's runs, and a slow start is not what it checks (measured:
# PIDOC's answer 10.5 s after its start beside its loop run on a loaded machine, 3-7 s alone).
SILENT_START_S = 30.0
STEP_NS = 10_000_000
SHORT_RUN_S = 2.0
HANDSHAKE = ('run info', 'state 0', 'desired trajectory')  # what the loop's step 0 needs
SETTLE_S = 0.5  # for answers in flight, before a check counts new ones
PROBE_NAME = 'vdp_check_probe'
# The plant's wait for its peers in the short run, from its own start: the handshake has
# passed with the probe by then, so only a slow start can use it, as PIDOC's of 10 s and
# more beside the loop's runs once did (15 s left 5 s to spare).
SHORT_RUN_STARTUP_S = 30.0


@dataclass
class Check:
    name: str
    ok: bool | None  # None: skipped
    detail: str

    def line(self) -> str:
        verdict = {True: 'pass', False: 'FAIL', None: 'skip'}[self.ok]
        return f'{verdict}: {self.name}' + (f': {self.detail}' if self.detail else '')


class Probe(Node):
    """Plays the plant for one controller: publishes states and the run status, and keeps
    what comes back."""

    def __init__(self, context, name=PROBE_NAME):
        super().__init__(name, context=context)
        self.clock_pub = self.create_publisher(message_type(CLOCK), CLOCK, STEP_QOS)
        self.state_pub = self.create_publisher(message_type(STATE), STATE, STEP_QOS)
        self.status_pub = self.create_publisher(message_type(RUN_STATUS), RUN_STATUS,
                                                LATCHED_QOS)
        self.commands, self.desired, self.infos, self.stats = [], [], [], []
        self.create_subscription(message_type(COMMAND), COMMAND, lambda m: self.commands.append(
            (stamp_ns(m.header.stamp), m.wrench.force.x)), STEP_QOS)
        self.create_subscription(message_type(DESIRED), DESIRED, lambda m: self.desired.append(
            stamp_ns(m.header.stamp)), STEP_QOS)
        self.create_subscription(message_type(RUN_INFO), RUN_INFO, lambda m: self.infos.append(
            parse_json(m.data) or {}), LATCHED_QOS)
        self.create_subscription(message_type(RUN_STATS), RUN_STATS, lambda m: self.stats.append(
            parse_json(m.data) or {}), LATCHED_QOS)

    def send_state(self, k, x=1.0, v=0.0, frame_id=''):
        clock = message_type(CLOCK)()
        stamp_from_ns(k * STEP_NS, clock.clock)
        state = write_state(state_message(effort=False), k * STEP_NS, x, v, frame_id=frame_id)
        self.clock_pub.publish(clock)
        self.state_pub.publish(state)

    def send_status(self, state):
        self.status_pub.publish(json_message({'state': state, 't': 0.0, 'reason': ''}))

    def answered(self, ns) -> bool:
        """Whether a command stamped `ns` has come."""
        return any(stamp == ns for stamp, _ in self.commands)


class ProbeSession:
    """The probe alone, in ROS domain `domain_id`, spun by wait_until."""

    def __init__(self, domain_id: int, probe_name=PROBE_NAME,
                 cancelled: threading.Event | None = None):
        self.cancelled = cancelled or threading.Event()  # once set, every wait ends at once
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(domain_id))
        self.probe = Probe(self.context, probe_name)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.probe)

    def wait_until(self, condition, timeout, every=None):
        """Spin until `condition()` or `timeout` s; `every()` is called each 50 ms (a resend)."""
        deadline, last = time.monotonic() + timeout, 0.0
        while time.monotonic() < deadline and not self.cancelled.is_set():
            if condition():
                return True
            if every and time.monotonic() - last > 0.05:
                every()
                last = time.monotonic()
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def close(self):
        self.executor.shutdown()
        self.probe.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Session(ProbeSession):
    """The controller's process and the probe, in a ROS domain of their own."""

    def __init__(self, argv, log: Path, cancelled: threading.Event | None = None,
                 probe_name=PROBE_NAME):
        self.lease = domain_lease()
        domain = self.lease.__enter__()
        super().__init__(domain, probe_name, cancelled)
        self.log = open(log, 'a')
        self.proc = subprocess.Popen(argv, env=run_environment(domain), stdout=self.log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     start_new_session=True, pass_fds=(domain.lock_fd,))

    def node_joined(self) -> bool:
        """Whether a node other than the probe has joined the session's domain (its own);
        hidden nodes (`_` first, as the ros2 tools' daemon) are not counted."""
        return any(name != self.probe.get_name() and not name.startswith('_')
                   for name in self.probe.get_node_names())

    def ended(self) -> bool:
        return self.proc.poll() is not None

    def log_ends(self) -> str:
        """`; its log ends: LINE`, the last line the node wrote, or nothing."""
        lines = Path(self.log.name).read_text(errors='replace').strip().splitlines()
        return f'; its log ends: {lines[-1].strip()}' if lines else ''

    def exit_code(self, timeout):
        """The node's exit code, or None if it still runs after `timeout` s."""
        deadline = time.monotonic() + timeout
        while not self.cancelled.is_set():
            try:
                return self.proc.wait(max(0.0, min(0.1, deadline - time.monotonic())))
            except subprocess.TimeoutExpired:
                if time.monotonic() >= deadline:
                    return None
        return None

    def close(self):
        if not self.ended():  # its whole group: `ros2 run` starts the node as a child
            kill_group_and_free(self.proc)
        super().close()
        self.lease.__exit__(None, None, None)
        self.log.close()


def controller_argv(name: str, command: str) -> list[str]:
    """How the controller is started: its executable, or the external node's command."""
    values = controller_ros_args(1.0, 5.0)
    spec = CONTROLLERS[name]
    if not spec.composable:  # a node of the user's own: its declared command, or the given
        return [*shlex.split(getattr(spec, 'command', '') or command), *values]
    return [executable(spec.executable_package, spec.executable), *spec.arguments, *values]


def announced(probe) -> dict | None:
    infos = [info for info in probe.infos if info.get('role') == 'controller']
    return infos[-1] if infos else None


def run_info_check(session) -> tuple[Check, dict | None]:
    """The check of the controller's run info, and the info (None if it sent none).  It is
    waited for START_S from its node's joining the graph, JOIN_S at most from its start."""
    probe = session.probe
    session.wait_until(lambda: announced(probe) or session.node_joined() or session.ended(),
                       JOIN_S)
    if announced(probe) is None and not session.node_joined():
        code = session.proc.poll()
        return Check('run info', False, 'no run info: ' + (
            f'its node did not join the graph within {JOIN_S:g} s of its start'
            if code is None else f'it exited with code {code} before its node joined the '
            'graph')), None
    session.wait_until(lambda: announced(probe) or session.ended(), START_S)
    info = announced(probe)
    if info is None:
        return Check('run info', False, f'no run info with role controller on {RUN_INFO} '
                     f'within {START_S:g} s of its node joining the graph'), None
    key = missing_key(info, ('node', *REQUIRED_KEYS['controller']))
    if key:
        return Check('run info', False, f'its run info lacks {key!r}: {json.dumps(info)}'), info
    return Check('run info', True, f"{info['node']}, controller {info['controller']!r}"), info


def answers_state_0(session) -> list[Check]:
    """State 0, sent every 50 ms as the plant does until it is answered."""
    probe = session.probe
    got = session.wait_until(lambda: probe.answered(0), ANSWER_S,
                             every=lambda: probe.send_state(0))
    if not got:
        stamps = sorted({ns for ns, _ in probe.commands})
        return [Check('state 0', False, f'answered state 0 with commands stamped {stamps} ns '
                      '(the stamp must be the state\'s, copied)' if stamps else
                      f'no command for state 0 within {ANSWER_S:g} s')]
    # Another topic: it may come after the command, or its first copies before the probe's
    # reader matched; the state is resent as the plant resends it.
    got = session.wait_until(lambda: 0 in probe.desired, ANSWER_S,
                             every=lambda: probe.send_state(0))
    desired = Check('desired trajectory', got, '' if got else
                    f'no {DESIRED} stamped 0 within {ANSWER_S:g} s (the recorder holds step 0 '
                    'until it has one)')
    return [Check('state 0', True, f'F = {probe.commands[-1][1]!r}'), desired]


def answers_a_resent_state(session) -> Check:
    probe = session.probe
    first = next(force for ns, force in probe.commands if ns == 0)
    session.wait_until(lambda: False, SETTLE_S)  # the answers to earlier copies come in
    count = len(probe.commands)
    probe.send_state(0)
    if not session.wait_until(lambda: len(probe.commands) > count, 2.0):
        return Check('resent state', False, 'did not answer state 0 sent again (a resent '
                     'state must be answered again, with the same messages)')
    ns, force = probe.commands[-1]
    same = ns == 0 and force == first
    return Check('resent state', same, '' if same else
                 f'answered it with a command stamped {ns} ns, F = {force!r} (first F = {first!r})')


def follows_frame_id(session, node: str) -> Check:
    """A state for another node is left alone; one for this node is answered."""
    probe = session.probe
    probe.send_state(1, frame_id='another_controller')
    if session.wait_until(lambda: probe.answered(STEP_NS), SETTLE_S):
        return Check('frame_id', False, "answered a state whose frame_id names another node")
    if not session.wait_until(lambda: probe.answered(STEP_NS), ANSWER_S,
                              every=lambda: probe.send_state(1, frame_id=node)):
        return Check('frame_id', False, f'did not answer a state whose frame_id is its name '
                     f'{node!r}')
    return Check('frame_id', True, '')


def ends_on_the_final_status(session) -> Check:
    probe = session.probe
    probe.send_status('finished')
    stats = session.wait_until(lambda: any(s.get('role') == 'controller' for s in probe.stats),
                               ANSWER_S)
    code = session.exit_code(10.0)
    if not stats:
        return Check('end of the run', False, f'no run stats on {RUN_STATS} after the final '
                     'run status')
    if code != 0:
        return Check('end of the run', False, 'still running 10 s after the final run status'
                     if code is None else f'exited with code {code} after a finished run')
    return Check('end of the run', True, 'run stats sent, exit code 0')


def ends_when_the_plant_falls_silent(session) -> Check:
    limit = PLANT_TIMEOUT_S + SILENT_EXTRA_S
    started = time.monotonic()
    code = session.exit_code(limit)
    if code is None:
        return Check('silent plant', False, f'still running {limit:g} s after the plant fell '
                     f'silent{session.log_ends()}')
    return Check('silent plant', code != 0, f'exited with code {code} '
                 f'{time.monotonic() - started:.1f} s after the last state' +
                 ('' if code else ' (a run that did not end must not exit 0)'))


def probe_checks(argv, log) -> list[Check]:
    """The checks against the controller alone but its end when the plant falls silent
    (silent_plant_check): run info, state 0, a resent state, frame_id, the final status."""
    checks = []
    session = Session(argv, log)
    try:
        check, info = run_info_check(session)
        checks.append(check)
        node = (info or {}).get('node', '').rsplit('/', 1)[-1]
        state_0 = answers_state_0(session)
        checks += state_0
        if not state_0[0].ok:
            return checks  # nothing more to ask of a node that does not answer
        checks.append(answers_a_resent_state(session))
        checks.append(follows_frame_id(session, node) if node else
                      Check('frame_id', None, 'its node is not known (no run info)'))
        checks.append(ends_on_the_final_status(session))
    finally:
        session.close()
    return checks


def silent_plant_check(argv, log, cancelled: threading.Event | None = None) -> Check:
    """A session of its own whose probe answers nothing after state 0: the controller must
    end (not exit 0) within its plant_timeout and a few seconds.  Once `cancelled` is set
    it ends at once, its check unreported."""
    session = Session(argv, log, cancelled, f'{PROBE_NAME}_silent')
    try:
        # The node's clock starts at its first state, so the wait for its answer is long.
        if not session.wait_until(lambda: session.probe.answered(0), SILENT_START_S,
                                  every=lambda: session.probe.send_state(0)):
            return Check('silent plant', False, f'no command for state 0 within '
                         f'{SILENT_START_S:g} s of its start, so its plant never '
                         f'began{session.log_ends()}')
        return ends_when_the_plant_falls_silent(session)
    finally:
        session.close()


def known_law(name: str):
    """force(t, x, v) of the controller at mu = 1, L = 5, where it is known here: the
    paper's laws and the plugins' (theirs with their defaults); None for the others."""
    spec = CONTROLLERS[name]
    if name in LAWS:
        return make_control_law(name, 5.0, 1.0, cooper2017_gains() if name != 'ff' else None)
    law_class = getattr(spec, 'law_class', None)
    if law_class is None:
        return None
    values = {key: parameter.default for key, parameter in law_parameters(law_class).items()}
    if spec.needs_dt:
        values['dt'] = 0.01
    return law_class(mu=1.0, lam=5.0, **values).force


def direct_loop_check(name: str, bag: str) -> Check:
    law = known_law(name)
    if law is None:
        return Check('direct loop', None, f'the law of {name} is not known here')
    record = read_run(bag)
    want = simulate(law, time_grid(0.01, SHORT_RUN_S), 1.0, 1.0, 0.0)
    for field in ('x', 'v', 'force'):
        got, expected = getattr(record, field), np.array(getattr(want, field))
        if not np.array_equal(got, expected):
            k = int(np.argmax(got != expected)) if got.shape == expected.shape else 0
            return Check('direct loop', False, f'{field} differs from the loop computed '
                         f'directly with its law, first at step {k}')
    return Check('direct loop', True, 'the bag equals the loop computed directly, bit for bit')


def loop_checks(name: str, command: str, folder: Path) -> list[Check]:
    """The whole loop with the launcher: a short run, and a switch to the controller and
    back."""
    result = run(RunConfig(bag=str(folder / 'short'), controller=name, t_end=SHORT_RUN_S,
                           controller_cmd=command,
                           params={'plant': {'startup_timeout': SHORT_RUN_STARTUP_S}}))
    checks = [Check('short run', result.ok, f'{result.steps} steps' if result.ok else
                    result.reason)]
    if result.ok:
        checks.append(direct_loop_check(name, result.bag))
    if name == EXTERNAL:
        return checks + [Check('switch', None, 'switching to or from the external controller '
                               'is not supported yet')]
    return checks + [switch_check(name, folder)]


def switch_check(name: str, folder: Path) -> Check:
    """A run of another controller that switches to this one at 0.5 s and back at 1 s."""
    other = 'c' if name != 'c' else 'ff'
    try:
        switched = run(RunConfig(bag=str(folder / 'switch'), controller=other, t_end=1.5,
                                 switch_at=((0.5, name), (1.0, other))))
    except ParameterError as error:  # a controller that cannot be switched to (PIDOC)
        return Check('switch', None, str(error))
    if not switched.ok:
        return Check('switch', False, switched.reason)
    active = read_run(switched.bag).active
    want = (CONTROLLERS[name].node_name, CONTROLLERS[other].node_name)
    ok = (active[60], active[110]) == want
    return Check('switch', ok, f'{other.upper()} to it at 0.5 s and back at 1 s' if ok else
                 f'step 60 was answered by {active[60]!r}, 110 by {active[110]!r}')


def check_controller(name: str, command: str = '') -> tuple[list[Check], Path]:
    """Every check of the controller `name` (or of the external node `command` starts),
    and the folder of its logs and bags."""
    one_of('controller', name, tuple(CONTROLLERS))
    if name == EXTERNAL and not command:
        raise ParameterError('controller_cmd: the external node is started by the check: '
                             'give --controller-cmd "COMMAND"')
    RunConfig(bag='check', controller=name, controller_cmd=command).check_external()
    folder = Path(tempfile.mkdtemp(prefix=f'vdp-check-{name}-'))
    argv, log = controller_argv(name, command), folder / 'controller.log'
    # The probes' participants get the loop's DDS settings, as the node does (Fast DDS
    # reads them at this process's first participant): their first announcements last
    # until the node has started.
    os.environ.setdefault(DDS_PROFILES_VARIABLE, dds_profiles())
    # The silent plant's session (its wait: the node's plant_timeout, 6 s) runs beside the
    # probe's and then the loop's runs, from the start, each in a ROS domain of its own;
    # the report keeps the checks' order.  Two nodes started at the same moment find each
    # other within a second with the loop's Fast DDS settings (docs/benchmark.md).
    cancelled = threading.Event()
    with ThreadPoolExecutor(max_workers=1) as beside:
        silent = beside.submit(silent_plant_check, argv, folder / 'silent-plant.log',
                               cancelled)
        try:
            checks = probe_checks(argv, log)
            broken = [c.name for c in checks if c.name in HANDSHAKE and c.ok is False]
            if 'state 0' in broken:  # nothing more to ask of a node that does not answer
                return checks + skipped_loop_checks(broken[0]), folder
            # A broken handshake: the loop would only wait out its startup and fail for it.
            loop = (skipped_loop_checks(broken[0]) if broken else
                    loop_checks(name, command, folder))
            return checks + [silent.result()] + loop, folder
        finally:
            cancelled.set()  # ended early, or by an error: the silent session ends at once


def skipped_loop_checks(failed: str) -> list[Check]:
    """The loop's checks, skipped since the handshake check `failed` did."""
    return [Check(loop, None, f'the handshake cannot succeed ({failed} failed)')
            for loop in ('short run', 'switch')]
