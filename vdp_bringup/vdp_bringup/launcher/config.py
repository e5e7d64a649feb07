"""What to run: a RunConfig, checked field by field, and the parameters it gives each node."""

import json
import os
import shlex
import shutil
import subprocess
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path
from typing import Any

from vdp_plant.bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from vdp_plant.dynamics import INTEGRATORS
from vdp_plant.errors import ParameterError, RunError
from vdp_plant.perturbations import (
    Perturbations,
    check_perturbation_plugins,
    perturbation_classes,
)
from vdp_plant.timebase import TimeGrid, time_grid
from vdp_plant.topics import DEFAULT_RECORDED_TOPICS
from vdp_plant.validation import check, finite_number, one_of

from ..axes import field_axes, run_axes
from ..controllers import CONTROLLERS, EXTERNAL, PLANTS, check_plugins
from ..cpus import check_loop_cpus, parse_cpus
from .executables import executable
from .params_file import check_params_file, typed

ROLES = ('plant', 'controller', 'recorder')
# Measured here (2 cores): the loop's rate and a bag's size per step, for the warnings.
STEPS_PER_S = {False: 2000.0, True: 6000.0}  # separate processes, composed
BAG_BYTES_PER_STEP = {'zstd': 160, 'lz4': 190, 'none': 480}  # the paper's 40 bags
A_DAY_S = 86400.0


@dataclass
class RunSettings:
    """What to run beside the loop variables: the case, the controllers, the graph and the
    bag.  `params` holds extra node parameters: {'plant': {'step_timeout': 2.0}}."""

    bag: str
    controller: str = 'ff'
    mu: float = 1.0
    lam: float = 5.0
    t_end: float = 50.0
    x0: tuple = (1.0, 0.0)
    integrator: str = 'rk4'
    params: dict = field(default_factory=dict)
    overwrite: bool = False
    params_files: tuple = ()  # ROS parameter files given to every node after ours
    switch_at: tuple = ()  # ((t, controller), ...): switches of the active controller
    domain_id: int = None  # None: a free one
    standby: tuple = ()  # more controllers side by side, to switch to at run time
    # Wall seconds for the whole run, start-up included (a limit that ends the run before
    # its step 0 leaves no bag); default from the number of steps.
    timeout: float = None
    compression: str = DEFAULT_COMPRESSION  # of the bag's chunks: zstd, lz4 or none
    controller_cmd: str = ''  # with controller 'external': the command that starts it
    # {axis: value} of the plugged-in perturbations' axes (docs/plugins.md)
    perturbations: dict = field(default_factory=dict)

    @property
    def timing_study(self) -> bool:
        """Whether the run measures timing: on the wall clock (the native plant's only
        clock), or under a CPU load, a real-time priority or pinned CPUs.  A sweep runs such
        runs one at a time, each in processes of its own, so that they do not load each
        other."""
        return self.clock == 'wall' or self.plant == 'native' or \
            bool(self.cpu_load or self.rt_priority or self.pinned_cpus)

    @property
    def pinned_cpus(self) -> str:
        """The CPUs of the loop (axis loop_cpus) in taskset's ranges; '' where it is not
        pinned (CPU 0 given as the number 0 is pinned)."""
        return parse_cpus('loop_cpus', self.loop_cpus)

    @property
    def own_processes(self) -> bool:
        """Whether the run needs processes of its own, no persistent graph: a timing study,
        or a controller that is a node of the user's own (it cannot be composed)."""
        return self.timing_study or not all(CONTROLLERS[c].composable
                                            for c in self.controllers())

    def controllers(self):
        """The controllers of the run, side by side: the first is active at t = 0."""
        return list(dict.fromkeys([self.controller] + [c for _, c in self.switch_at]
                                  + list(self.standby)))

    def axis_value(self, name: str):
        """The value of the loop variable `name` (axes.py) in this run."""
        axis = run_axes()[name]
        if axis.holder == 'controller':
            return self.params.get('controller', {}).get(name, axis.axis.default)
        if hasattr(self, name):
            return getattr(self, name)
        return self.perturbations.get(name, axis.axis.default)

    def set_axis(self, name: str, value) -> None:
        """Set the loop variable `name` from `value` (text or a YAML value), checked."""
        axis = run_axes()[name]
        value = axis.parse(value)
        if callable(axis.holder):
            axis.holder(self, value)
        elif axis.holder == 'controller':
            self.params = {**self.params, 'controller': {
                **self.params.get('controller', {}), name: value}}
        elif hasattr(self, name):
            setattr(self, name, value)
        else:
            self.perturbations = {**self.perturbations, name: value}

    def validated(self) -> TimeGrid:
        """Check every field; raises ParameterError with a one-line message."""
        check_plugins()
        check_perturbation_plugins()
        one_of('controller', self.controller, tuple(CONTROLLERS))
        one_of('integrator', self.integrator, INTEGRATORS)
        check('mu', self.mu)
        check('lam', self.lam)
        if len(self.x0) != 2:
            raise ParameterError(f'x0: must be two numbers (x, dx/dt), got {self.x0!r}')
        for value in self.x0:
            check('x0', value)
        held_here = tuple(name for name, axis in run_axes().items()
                          if axis.perturbation and not hasattr(self, name))
        for name in self.perturbations:  # a plugged-in perturbation's; a built-in's is a field
            one_of('perturbations', name, held_here)
        for axis in run_axes().values():
            value = self.axis_value(axis.name) if not callable(axis.holder) else None
            if value is not None:
                axis.parse(value)
        grid = time_grid(self.dt, self.t_end)
        if self.rt_priority:
            check_rt_priority(self.rt_priority)
        if self.pinned_cpus:
            check_loop_cpus(self.pinned_cpus, self.composed)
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
        self.check_backend()
        self.check_plant()
        for path in self.params_files:
            if not Path(path).is_file():
                raise ParameterError(f'params_file: no file at {path}')
            check_params_file(path)
        return grid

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
        if self.composed:
            for controller in self.controllers():
                if not CONTROLLERS[controller].composable:
                    CONTROLLERS[controller].load_class()  # refuses: no node class of ours
        if EXTERNAL in self.controllers() and len(self.controllers()) > 1:
            # Its node name is the user's, unknown here: declare the node (docs/plugins.md).
            raise ParameterError(f'switch_at: switching to or from the {EXTERNAL} controller '
                                 'is not supported; declare your node as a controller of its '
                                 'own (docs/plugins.md) to switch to it')

    def check_backend(self):
        """The direct backend runs lockstep studies of the project's own nodes: what is about
        timing, processes or a node of the user's own needs DDS."""
        if self.backend != 'direct':
            return
        if self.timing_study:
            raise ParameterError('backend: direct runs in lockstep, in one process; the wall '
                                 'clock, --cpu-load, --rt-priority and --loop-cpus need '
                                 '--backend dds')
        outside = [c for c in self.controllers() if not CONTROLLERS[c].composable]
        if outside:
            raise ParameterError(f'backend: the {outside[0]} controller is a node of its own '
                                 'process; it runs over DDS only (--backend dds)')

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

    def plant_parameters(self) -> dict:
        """The plant's parameters: the case, the grid, the clock, and every setting of every
        perturbation (vdp_plant.perturbations), typed as the plant declares them; the
        native plant has no perturbations (check_plant refuses an active one)."""
        params = {'mu': float(self.mu), 'x0': float(self.x0[0]), 'v0': float(self.x0[1]),
                  'dt': float(self.dt), 't_end': float(self.t_end),
                  'integrator': self.integrator, 'clock': self.clock,
                  'real_time_factor': float(self.real_time_factor)}
        return params if self.plant == 'native' else {**params, **self.perturbation_settings()}

    def perturbation_settings(self) -> dict:
        """{setting: value} of every perturbation's settings, typed as the plant declares them."""
        params = {}
        for cls in perturbation_classes():
            settings = cls.settings_from_axes({axis.name: self.axis_value(axis.name)
                                               for axis in cls.declared_axes()})
            params.update({s.name: typed(s.ros_type, settings[s.name]) for s in cls.settings})
        return params

    def check_plant(self):
        """The native plant (vdp_native) runs the ideal loop on the wall clock with one
        controller, in a process of its own: what it does not do is refused by name."""
        if self.plant != 'native':
            return
        reference = "vdp_plant's plant (--plant python)"
        active = [p.name for p in Perturbations.from_settings(self.perturbation_settings()).items]
        refusals = (
            (self.clock != 'wall', 'clock: the native plant runs on the wall clock only; '
             f'lockstep needs {reference}'),
            (self.integrator != 'rk4', 'integrator: the native plant integrates with rk4 only; '
             f'{self.integrator} needs {reference}'),
            (self.composed, 'composed: the native plant runs in a process of its own'),
            (len(self.controllers()) > 1, 'switch_at: the native plant runs one controller; '
             f'switches need {reference}'),
            (bool(active), f"plant: the native plant runs the ideal loop; the perturbation "
             f"{', '.join(active)} needs {reference}"),
        )
        for refused, why in refusals:
            if refused:
                raise ParameterError(why)
        try:
            executable(*PLANTS['native'])
        except RunError as error:
            raise ParameterError(f'plant: native is not built here ({error}); scripts/setup '
                                 'builds it where a C compiler and cmake are') from None

    def node_parameters(self):
        """{role: {parameter: value}} handed to the nodes."""
        # Over DDS the nodes follow /clock; on the direct backend nothing reads their clock
        # (every message carries its step's stamp), and following it would cost a fifth of
        # a step.  It is rclpy's parameter, not the nodes': no run info records it.
        sim_time = self.backend == 'dds'
        params = {
            'plant': self.plant_parameters(),
            'controller': {'mu': float(self.mu if self.model_mu is None else self.model_mu),
                           'lam': float(self.lam), 'use_sim_time': sim_time},
            'recorder': {'bag': str(Path(self.bag).resolve()), 'use_sim_time': sim_time,
                         'compression': self.compression},
        }
        if self.timing_study:
            # How a timing study's run was started; a lockstep run's bag is the same
            # however it was (composed or not, on a persistent graph or not).
            params['recorder']['launch'] = json.dumps({
                'composed': bool(self.composed), 'cpu_load': int(self.cpu_load),
                'rt_priority': int(self.rt_priority), 'plant': self.plant,
                'loop_cpus': self.pinned_cpus})
        elif self.backend != 'dds':  # the same bag, but a reader may want to know
            params['recorder']['launch'] = json.dumps({'backend': self.backend})
        topics = recorded_topics(self.controller)
        if topics != DEFAULT_RECORDED_TOPICS:
            params['recorder']['topics'] = topics
        if CONTROLLERS[self.controller].uses_gains:
            params['controller']['gains'] = self.gains
        if len(self.controllers()) > 1:
            params['plant']['active_controller'] = CONTROLLERS[self.controller].node_name
            params['plant']['standby'] = ';'.join(
                CONTROLLERS[c].node_name for c in self.controllers()[1:])
            params['recorder']['require_controllers'] = len(self.controllers())
        if self.switch_at:
            params['plant']['switch_at'] = ';'.join(
                f'{float(when):g}:{CONTROLLERS[c].node_name}' for when, c in self.switch_at)
        for role, extra in self.params.items():
            params[role].update(extra)
        return params


# RunConfig: RunSettings and a field for every built-in loop variable (axes.py), its default
# the axis's.
RunConfig = make_dataclass('RunConfig', [
    (axis.name, Any, field(default=axis.axis.default)) for axis in field_axes()],
    bases=(RunSettings,), namespace={'__doc__': """What to run: the case, the controllers, the
    graph, the bag (RunSettings), and every built-in loop variable of axes.py as a field
    (noise_std, delay_steps, force_limit, dt, clock, ...)."""})
RunConfig.__module__ = __name__


def recorded_topics(controller: str) -> list:
    """The topics the recorder is told to record: the loop's and the controller's own.  The
    plant's own (the true state, the timing) it records as the plant announces them."""
    return DEFAULT_RECORDED_TOPICS + list(CONTROLLERS[controller].extra_topics)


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
