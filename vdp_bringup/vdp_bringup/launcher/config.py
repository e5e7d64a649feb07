"""What to run: a RunConfig, checked field by field, and the parameters it gives each node."""

import json
import os
import shlex
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from vdp_controllers.laws import GAIN_SETS
from vdp_plant.actuator import Actuator
from vdp_plant.bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from vdp_plant.dynamics import INTEGRATORS
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import Disturbance, SensorNoise
from vdp_plant.timebase import TimeGrid, time_grid
from vdp_plant.timing import CLOCKS
from vdp_plant.topics import DEFAULT_RECORDED_TOPICS, TIMING, TRUE_STATE
from vdp_plant.validation import check, finite_number, one_of, whole_number

from ..controllers import CONTROLLERS, EXTERNAL, check_plugins
from .params_file import check_params_file

ROLES = ('plant', 'controller', 'recorder')
# Measured here (2 cores): the loop's rate and a bag's size per step, for the warnings.
STEPS_PER_S = {False: 2000.0, True: 6000.0}  # separate processes, composed
BAG_BYTES_PER_STEP = {'zstd': 150, 'lz4': 190, 'none': 470}  # the paper's 40 bags
A_DAY_S = 86400.0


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
    delay_steps: int = 0  # steps a command waits before it acts (vdp_plant.actuator)
    force_limit: float = 0.0  # the actuator's |F| at most; 0: no limit
    params: dict = field(default_factory=dict)
    composed: bool = False
    overwrite: bool = False
    params_files: tuple = ()  # ROS parameter files given to every node after ours
    switch_at: tuple = ()  # ((t, controller), ...): switches of the active controller
    domain_id: int = None  # None: a free one
    standby: tuple = ()  # more controllers side by side, to switch to at run time
    timeout: float = None  # wall seconds for the whole run; default from the number of steps
    compression: str = DEFAULT_COMPRESSION  # of the bag's chunks: zstd, lz4 or none
    controller_cmd: str = ''  # with controller 'external': the command that starts it
    clock: str = 'lockstep'  # or 'wall': the plant steps on the wall clock (timing.py)
    real_time_factor: float = 1.0  # on the wall clock, simulated s per wall s
    cpu_load: int = 0  # busy processes started beside the run, for timing studies
    rt_priority: int = 0  # SCHED_FIFO priority of the run's processes; 0: none

    @property
    def timing_study(self) -> bool:
        """Whether the run measures timing: on the wall clock, or under a CPU load or a
        real-time priority.  A sweep runs such runs one at a time, each in processes of its
        own, so that they do not load each other."""
        return self.clock == 'wall' or bool(self.cpu_load or self.rt_priority)

    def controllers(self):
        """The controllers of the run, side by side: the first is active at t = 0."""
        return list(dict.fromkeys([self.controller] + [c for _, c in self.switch_at]
                                  + list(self.standby)))

    def validated(self) -> TimeGrid:
        """Check every field; raises ParameterError with a one-line message."""
        check_plugins()
        one_of('controller', self.controller, tuple(CONTROLLERS))
        one_of('integrator', self.integrator, INTEGRATORS)
        one_of('gains', self.gains, GAIN_SETS)
        check('mu', self.mu)
        check('lam', self.lam)
        if len(self.x0) != 2:
            raise ParameterError(f'x0: must be two numbers (x, dx/dt), got {self.x0!r}')
        for value in self.x0:
            check('x0', value)
        grid = time_grid(self.dt, self.t_end)
        if self.model_mu is not None:
            check('model_mu', self.model_mu)
        SensorNoise(self.noise_std, self.noise_seed)
        Disturbance(*self.disturbance)
        Actuator(self.delay_steps, self.force_limit)
        self.check_timing()
        for role in self.params:
            one_of('param', role, ROLES)
        if not self.bag:
            raise ParameterError('bag: must name the bag directory to create')
        one_of('compression', self.compression, tuple(COMPRESSIONS))
        for when, controller in self.switch_at:
            finite_number('switch_at', when, nonnegative=True)
            one_of('switch_at', controller, tuple(CONTROLLERS))
        for controller in self.standby:
            one_of('standby', controller, tuple(CONTROLLERS))
        if len(self.controllers()) > 1 and 'pidoc' in self.controllers():
            raise ParameterError('switch_at: switching to or from pidoc is not supported yet')
        self.check_external()
        for path in self.params_files:
            if not Path(path).is_file():
                raise ParameterError(f'params_file: no file at {path}')
            check_params_file(path)
        return grid

    def check_timing(self):
        """The clock, the CPU load and the real-time priority of a timing study."""
        one_of('clock', self.clock, CLOCKS)
        check('real_time_factor', self.real_time_factor)
        whole_number('cpu_load', self.cpu_load)
        priority = whole_number('rt_priority', self.rt_priority)
        if priority:
            check_rt_priority(priority)

    def check_external(self):
        """The external controller (docs/protocol.md) runs alone, in a process of its own."""
        if self.controller_cmd and self.controller != EXTERNAL:
            raise ParameterError(f'controller_cmd: starts an external controller; give '
                                 f'--controller {EXTERNAL} with it')
        if self.controller_cmd:
            try:
                shlex.split(self.controller_cmd)
            except ValueError as error:
                raise ParameterError(f'controller_cmd: cannot split {self.controller_cmd!r}: '
                                     f'{error}') from None
        if EXTERNAL not in self.controllers():
            return
        if self.composed:
            CONTROLLERS[EXTERNAL].load_class()  # refuses: it is not a node class of ours
        if len(self.controllers()) > 1:
            raise ParameterError(f'switch_at: switching to or from the {EXTERNAL} controller '
                                 'is not supported yet')

    def warnings(self, grid: TimeGrid) -> list[str]:
        """One-line warnings on a run that is not refused but may not be meant: longer than
        a day at the measured rate, or a bag larger than the free disk space."""
        lines = []
        rate = STEPS_PER_S[self.composed]
        if grid.n_steps / rate > A_DAY_S:
            lines.append(f'warning: t_end: {grid.n_steps} steps take about '
                         f'{grid.n_steps / rate / A_DAY_S:.1f} days at ~{rate:.0f} steps/s')
        per_step = BAG_BYTES_PER_STEP[self.compression]
        need = (grid.n_steps + 1) * per_step
        folder = Path(self.bag).resolve().parent
        free = shutil.disk_usage(next(p for p in (folder, *folder.parents) if p.exists())).free
        if need > free:
            lines.append(f'warning: bag: about {need / 1e9:.3g} GB at {per_step} bytes '
                         f'a step, but {free / 1e9:.3g} GB are free under {Path(self.bag).parent}')
        return lines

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
                      'disturbance_frequency': float(frequency),
                      'delay_steps': int(self.delay_steps),
                      'force_limit': float(self.force_limit), 'clock': self.clock,
                      'real_time_factor': float(self.real_time_factor)},
            'controller': {'mu': float(self.mu if self.model_mu is None else self.model_mu),
                           'lam': float(self.lam), 'use_sim_time': True},
            'recorder': {'bag': str(Path(self.bag).resolve()), 'use_sim_time': True,
                         'compression': self.compression},
        }
        if self.timing_study:
            # How a timing study's run was started; a lockstep run's bag is the same
            # however it was (composed or not, on a persistent graph or not).
            params['recorder']['launch'] = json.dumps({
                'composed': bool(self.composed), 'cpu_load': int(self.cpu_load),
                'rt_priority': int(self.rt_priority)})
        topics = recorded_topics(self.controller, self.noise_std, self.clock)
        if topics != DEFAULT_RECORDED_TOPICS:
            params['recorder']['topics'] = topics
        if CONTROLLERS[self.controller].uses_gains:
            params['controller']['gains'] = self.gains
        if len(self.controllers()) > 1:
            params['plant']['active_controller'] = CONTROLLERS[self.controller].node_name
            params['recorder']['require_controllers'] = len(self.controllers())
        if self.switch_at:
            params['plant']['switch_at'] = ';'.join(
                f'{float(when):g}:{CONTROLLERS[c].node_name}' for when, c in self.switch_at)
        for role, extra in self.params.items():
            params[role].update(extra)
        return params


def recorded_topics(controller: str, noise_std: float = 0.0, clock: str = 'lockstep') -> list:
    """The topics the recorder records: the loop's, the controller's own, the true state
    under sensor noise, the timing on the wall clock."""
    return DEFAULT_RECORDED_TOPICS + list(CONTROLLERS[controller].extra_topics) + \
        ([TRUE_STATE] if noise_std else []) + ([TIMING] if clock == 'wall' else [])


def check_rt_priority(priority: int) -> None:
    """Refuse a real-time priority this machine does not grant, before anything starts:
    `chrt` (util-linux) runs the processes under SCHED_FIFO, which needs CAP_SYS_NICE or an
    rtprio limit (ulimit -r)."""
    if shutil.which('chrt') is None:
        raise ParameterError('rt_priority: needs chrt (util-linux) on the PATH to set SCHED_FIFO')
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= priority <= high:
        raise ParameterError(f'rt_priority: must be {low}..{high} (SCHED_FIFO), got {priority}')
    probe = subprocess.run(['chrt', '-f', str(priority), 'true'], capture_output=True,
                           text=True, check=False)
    if probe.returncode:
        said = (probe.stderr.strip().splitlines() or [f'exit {probe.returncode}'])[-1]
        raise ParameterError(f'rt_priority: SCHED_FIFO {priority} is not permitted here ({said}; '
                             'it needs CAP_SYS_NICE or an rtprio limit, ulimit -r)')
