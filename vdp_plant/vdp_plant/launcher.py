"""Start a run's node graph from Python and report how it went.

`run(RunConfig(...))` starts recorder, controller and plant as separate
processes (the installed executables, found the way `ros2 run` finds them),
or all three in one `composed` process, in a ROS domain of their own with
localhost-only discovery, so that concurrent runs never see each other.
"""

import fcntl
import os
import shutil
import signal
import subprocess
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from .bag import bag_metadata, custom_data, salvageable_messages
from .dynamics import INTEGRATORS
from .perturbations import Disturbance, SensorNoise
from .protocol import ACK_TIMEOUT_S, DEFAULT_RECORDED_TOPICS, STATE, TRUE_STATE
from .registry import COMPOSED, CONTROLLERS, PLANT, RECORDER
from .timebase import time_grid
from .validation import ParameterError, finite_number, one_of

ROLES = ('plant', 'controller', 'recorder')
DOMAIN_IDS = range(1, 101)  # a safe range for Fast DDS's port arithmetic on one host
PEER_EXIT_GRACE_S = 15.0


@dataclass
class RunConfig:
    """What to run.  `params` holds extra node parameters: {'plant': {'step_timeout': 2.0}}."""

    bag: str
    controller: str = 'ff'
    mu: float = 1.0
    lam: float = 5.0
    t_end: float = 50.0
    dt: float = 0.01
    x0: tuple = (1.0, 0.0)
    integrator: str = 'rk4'
    gains: str = 'cooper2017'
    model_mu: float = None  # the controllers' model of mu; None: the plant's mu
    noise_std: float = 0.0  # sensor noise on the published state
    noise_seed: int = 0
    disturbance: tuple = ('none', 0.0, 0.0, 1.0)  # kind, amplitude, start, frequency
    params: dict = field(default_factory=dict)
    composed: bool = False
    overwrite: bool = False
    params_files: tuple = ()  # ROS parameter files given to every node after ours
    switch_at: tuple = ()  # ((t, controller), ...): switches of the active controller
    domain_id: int = None  # None: a free one
    standby: tuple = ()  # more controllers side by side, to switch to at run time
    timeout: float = None  # wall seconds for the whole run; default from the number of steps

    def controllers(self):
        """The controllers of the run, side by side: the first is active at t = 0."""
        return list(dict.fromkeys([self.controller] + [c for _, c in self.switch_at]
                                  + list(self.standby)))

    def validated(self):
        """Check every field; raises ParameterError with a one-line message."""
        one_of('controller', self.controller, tuple(CONTROLLERS))
        one_of('integrator', self.integrator, INTEGRATORS)
        from vdp_controllers.laws import GAIN_SETS  # the controllers own their gain sets
        one_of('gains', self.gains, GAIN_SETS)
        finite_number('mu', self.mu, nonnegative=True)
        finite_number('lam', self.lam, positive=True)
        if len(self.x0) != 2:
            raise ParameterError(f'x0: must be two numbers (x, dx/dt), got {self.x0!r}')
        for value in self.x0:
            finite_number('x0', value)
        grid = time_grid(self.dt, self.t_end)
        if self.model_mu is not None:
            finite_number('model_mu', self.model_mu, nonnegative=True)
        SensorNoise(self.noise_std, self.noise_seed)
        Disturbance(*self.disturbance)
        for role in self.params:
            one_of('param', role, ROLES)
        if not self.bag:
            raise ParameterError('bag: must name the bag directory to create')
        for when, controller in self.switch_at:
            finite_number('switch_at', when, nonnegative=True)
            one_of('switch_at', controller, tuple(CONTROLLERS))
        for controller in self.standby:
            one_of('standby', controller, tuple(CONTROLLERS))
        if len(self.controllers()) > 1 and 'pidoc' in self.controllers():
            raise ParameterError('switch_at: switching to or from pidoc is not supported yet')
        for path in self.params_files:
            if not Path(path).is_file():
                raise ParameterError(f'params_file: no file at {path}')
        return grid

    def node_parameters(self):
        """{role: {parameter: value}} handed to the nodes."""
        kind, amplitude, start, frequency = self.disturbance
        params = {
            'plant': {'mu': float(self.mu), 'x0': float(self.x0[0]), 'v0': float(self.x0[1]),
                      'dt': float(self.dt), 't_end': float(self.t_end),
                      'integrator': self.integrator, 'noise_std': float(self.noise_std),
                      'noise_seed': int(self.noise_seed), 'disturbance': kind,
                      'disturbance_amplitude': float(amplitude),
                      'disturbance_start': float(start),
                      'disturbance_frequency': float(frequency)},
            'controller': {'mu': float(self.mu if self.model_mu is None else self.model_mu),
                           'lam': float(self.lam), 'use_sim_time': True},
            'recorder': {'bag': str(Path(self.bag).resolve()), 'use_sim_time': True},
        }
        extra_topics = list(CONTROLLERS[self.controller].extra_topics)
        if self.noise_std:
            extra_topics.append(TRUE_STATE)
        if extra_topics:
            params['recorder']['topics'] = DEFAULT_RECORDED_TOPICS + list(extra_topics)
        if CONTROLLERS[self.controller].uses_gains:
            params['controller']['gains'] = self.gains
        if len(self.controllers()) > 1:
            params['plant']['active_controller'] = CONTROLLERS[self.controller].node_name
        if self.switch_at:
            params['plant']['switch_at'] = ';'.join(
                f'{float(when):g}:{CONTROLLERS[c].node_name}' for when, c in self.switch_at)
        for role, extra in self.params.items():
            params[role].update(extra)
        return params


@dataclass
class RunResult:
    status: str  # 'finished', 'failed', 'diverged', 'refused' (bad input) or 'interrupted'
    reason: str
    steps: int
    wall_s: float
    bag: str
    returncodes: dict
    logs: dict = field(repr=False, default_factory=dict)
    peak_rss_mb: dict = field(default_factory=dict)  # per process, as last seen in /proc

    @property
    def ok(self):
        return self.status == 'finished'

    def summary(self):
        line = f'{self.status}: {self.steps} steps in {self.wall_s:.2f} s, bag {self.bag}'
        return f'{line} ({self.reason})' if self.reason else line


def executable(package, name):
    """Path of an installed executable, looked up the way `ros2 run` does."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise ParameterError(f'package {package!r} not found: build ros_ws and source '
                             'ros_ws/install/setup.bash (scripts/setup does both)') from None
    path = Path(prefix, 'lib', package, name)
    if not os.access(path, os.X_OK):
        raise ParameterError(f'executable {name!r} not found in package {package!r} ({path})')
    return str(path)


@contextmanager
def domain_lease(domain_id=None):
    """A ROS domain id no other run on this host holds, held until the block ends."""
    folder = Path(tempfile.gettempdir(), 'vdp-ros-domains')
    folder.mkdir(exist_ok=True)
    candidates = [domain_id] if domain_id is not None else \
        sorted(DOMAIN_IDS, key=lambda d: (d - os.getpid()) % len(DOMAIN_IDS))
    for candidate in candidates:
        lock = open(folder / f'{candidate}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        try:
            yield candidate
        finally:
            lock.close()
        return
    if domain_id is not None:
        raise ParameterError(f'domain_id: {domain_id} is held by another run on this host')
    raise RuntimeError(f'every ROS domain id in {candidates[0]}..{candidates[-1]} is in use')


def prepare_bag_path(bag, overwrite):
    path = Path(bag)
    if path.exists():
        if not overwrite:
            raise ParameterError(f'bag: {path} exists already; choose a new path or overwrite')
        if not path.is_dir() or not (path / 'metadata.yaml').exists() and \
                not any(path.glob('*.mcap')):
            raise ParameterError(f'bag: {path} exists and is not a bag; not overwriting it')
        shutil.rmtree(path)
    if not path.parent.is_dir():
        raise ParameterError(f'bag: the folder {path.parent} does not exist')


def write_params_file(folder, config):
    """The run's parameters as a ROS parameter file, one section per node."""
    params = config.node_parameters()
    document = {f'/{PLANT[2]}': {'ros__parameters': params['plant']},
                f'/{RECORDER[2]}': {'ros__parameters': params['recorder']}}
    for controller in config.controllers():
        spec = CONTROLLERS[controller]
        values = dict(params['controller'])
        if not spec.uses_gains:
            values.pop('gains', None)
        elif 'gains' not in values:
            values['gains'] = config.gains
        document[f'/{spec.node_name}'] = {'ros__parameters': values}
    path = Path(folder, 'params.yaml')
    path.write_text(yaml.safe_dump(document, sort_keys=True))
    return str(path)


def commands(config, params_file):
    """{role: argv} of the processes of the run."""
    spec = CONTROLLERS[config.controller]
    ros_args = ['--ros-args', '--params-file', params_file]
    for extra in config.params_files:
        ros_args += ['--params-file', str(Path(extra).resolve())]
    if config.composed:
        chosen = [arg for c in config.controllers() for arg in ('--controller', c)]
        return {'composed': [executable(*COMPOSED), *chosen, *ros_args]}
    argvs = {'recorder': [executable(*RECORDER[:2]), *ros_args],
             'controller': [executable(spec.package, spec.executable), *ros_args]}
    for controller in config.controllers()[1:]:  # side by side, inactive until switched to
        other = CONTROLLERS[controller]
        argvs[f'controller_{controller}'] = [executable(other.package, other.executable),
                                             *ros_args]
    argvs['plant'] = [executable(*PLANT[:2]), *ros_args]
    return argvs


def stop(processes, grace_s=5.0):
    """SIGINT every live process (nodes close cleanly on it), SIGKILL what is left."""
    for proc in processes.values():
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + grace_s
    for proc in processes.values():
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def peak_rss_mb(pid):
    """The high-water mark of a live process's resident memory, from /proc."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmHWM:'):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def supervise(processes, main_role, timeout, peaks, grace_s, interrupt=None):
    """Wait for `main_role` to exit and for the others to follow; note each process's peak
    memory in `peaks`.  A process that refuses its configuration (exit 2) stops the run at
    once, and so does the recorder's death (a run without its record is worthless); a
    controller that dies leaves the plant `grace_s` to notice and record why.
    Returns the role that failed first (or 'timeout'), None if none did."""
    deadline = time.monotonic() + timeout
    culprit = None
    while True:
        now = time.monotonic()
        for role, proc in processes.items():
            peaks[role] = peak_rss_mb(proc.pid) or peaks.get(role)
        if interrupt is not None and interrupt.is_set():
            raise KeyboardInterrupt
        code = processes[main_role].poll()
        if code == 2:  # it refused its configuration: the others would wait for it forever
            stop(processes)
            return main_role
        if code is not None:  # the run ended (well or not) and was announced to the others
            break
        if culprit is None:
            failed = [role for role, proc in processes.items() if proc.poll() not in (None, 0)]
            if failed:
                culprit = failed[0]
                # A refused configuration, or a lost record: nothing worth waiting for.
                if processes[culprit].returncode == 2 or culprit == 'recorder':
                    stop(processes)
                    return culprit
                deadline = min(deadline, now + grace_s)
        if now > deadline:
            stop(processes)
            return culprit or 'timeout'
        time.sleep(0.02)
    deadline = time.monotonic() + PEER_EXIT_GRACE_S
    for role, proc in processes.items():
        while proc.poll() is None and time.monotonic() < deadline:
            peaks[role] = peak_rss_mb(proc.pid) or peaks.get(role)
            time.sleep(0.02)
        if proc.poll() is None:
            stop(processes)
            return culprit or role
    if culprit is None:
        # The main process's own exit code is explained by the run status in the bag.
        culprit = next((role for role, proc in processes.items()
                        if proc.returncode and role != main_role), None)
    return culprit


def read_outcome(bag):
    """(status dict, recorder dict, state count) from a bag's metadata; None where absent."""
    try:
        custom = custom_data(bag)
        states = [t for t in bag_metadata(bag)['topics_with_message_count']
                  if t['topic_metadata']['name'] == STATE]
    except (OSError, KeyError, TypeError, ValueError):  # a missing or broken bag is reported
        return None, None, 0
    return custom.get('vdp.status'), custom.get('vdp.recorder'), \
        states[0]['message_count'] if states else 0


def last_error_line(log):
    lines = [line for line in log.splitlines() if line.strip()]
    for line in reversed(lines):
        if 'error' in line.lower():
            return line.split(']: ', 1)[-1].strip()
    return lines[-1].strip() if lines else ''


def run(config, interrupt=None, on_start=None):
    """Run `config`'s graph to its end; returns a RunResult (never raises for a failed run).
    Setting the threading.Event `interrupt` stops the run as Ctrl-C does; `on_start` is
    called with {role: pid} once the processes are started (to watch them, or fault tests)."""
    grid = config.validated()
    prepare_bag_path(config.bag, config.overwrite)
    timeout = config.timeout or 120.0 + 0.02 * grid.n_steps
    workdir = tempfile.mkdtemp(prefix='vdp-run-')
    processes, logs, peaks, interrupted, culprit = {}, {}, {}, False, None
    started = time.monotonic()
    try:
        params_file = write_params_file(workdir, config)
        argvs = commands(config, params_file)
        with domain_lease(config.domain_id) as domain_id:
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
            env.pop('ROS_LOCALHOST_ONLY', None)
            for role, argv in argvs.items():
                with open(Path(workdir, f'{role}.log'), 'w') as log:
                    processes[role] = subprocess.Popen(
                        argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                        stdin=subprocess.DEVNULL, start_new_session=True)
            if on_start:
                on_start({role: proc.pid for role, proc in processes.items()})
            try:
                step_timeout = float(config.params.get('plant', {}).get('step_timeout', 5.0))
                culprit = supervise(processes, 'composed' if config.composed else 'plant',
                                    timeout, peaks, step_timeout + ACK_TIMEOUT_S + 5.0, interrupt)
            except KeyboardInterrupt:
                interrupted = True
                stop(processes)
        wall = time.monotonic() - started
        for role in processes:
            logs[role] = Path(workdir, f'{role}.log').read_text(errors='replace')
    finally:
        stop(processes)  # a no-op for processes that have ended
        shutil.rmtree(workdir, ignore_errors=True)
    result = outcome(config, processes, logs, culprit, interrupted, wall, timeout)
    result.peak_rss_mb = peaks
    return result


def outcome(config, processes, logs, culprit, interrupted, wall, timeout):
    returncodes = {role: proc.returncode for role, proc in processes.items()}
    status, recorder, steps = read_outcome(config.bag)
    state, reason = 'failed', ''
    if interrupted:
        state, reason = 'interrupted', 'stopped by Ctrl-C or SIGTERM'
    elif culprit == 'timeout':
        reason = f'the run did not end within its {timeout:g} s limit'
    elif culprit is not None:
        code = returncodes.get(culprit)
        if code == 2:
            state = 'refused'  # a node rejected its configuration
        reason = f'{culprit} exited with code {code}: ' \
                 f'{last_error_line(logs.get(culprit, "") or logs.get("composed", ""))}'
        if status and status.get('state') != 'finished':
            reason = f"{status['state']}: {status.get('reason', '')} ({culprit} exited with " \
                     f'code {code})'
        if culprit == 'recorder' and status is None:
            reason += f'; the bag was not finalized: {salvageable_messages(config.bag)} ' \
                      'messages are readable from its MCAP, up to the last complete chunk'
    elif status is None:
        reason = 'the bag has no run status: ' + last_error_line(
            logs.get('recorder', logs.get('composed', '')))
    elif status['state'] != 'finished':
        state, reason = status['state'], status.get('reason', '')
    elif not (recorder and recorder.get('complete')):
        reason = 'the bag is incomplete: ' + last_error_line(
            logs.get('recorder', logs.get('composed', '')))
    elif any(returncodes.values()):
        bad = next(role for role, code in returncodes.items() if code)
        reason = f'{bad} exited with code {returncodes[bad]}: {last_error_line(logs[bad])}'
    else:
        state = 'finished'
    return RunResult(state, reason, steps, wall, str(config.bag), returncodes, logs)
