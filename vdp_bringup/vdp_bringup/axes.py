"""Every loop variable a run, a sweep or a report knows, declared once: its name (the
`vdp run --name-with-dashes` option, the launch argument, the sweep axis and the key of the
recorded variant), type, default, check, help, where it goes in a run, how a bag records it,
and its size and title on the robustness figures.

The perturbations' axes come from the foundation's declarations (vdp_plant.perturbations),
a user's plugged-in perturbations among them; the rest are declared here.  `RunConfig`'s
fields and checks, the node parameters, the command line's options, the launch file's
arguments, the sweep's axes, `apply_variant` and `recorded_variant`, and the figures'
titles are all derived from `run_axes()` (docs/architecture.md: how to add one).
"""

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cache
from typing import Any, NamedTuple

from vdp_controllers.laws import GAIN_SETS, peak_feedforward_force
from vdp_controllers.parameters import GAINS
from vdp_dpc import PARAMETERS as DPC
from vdp_dpc import POLICIES
from vdp_pidoc import MODES
from vdp_pidoc import PARAMETERS as PIDOC
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import Axis, perturbation_classes
from vdp_plant.perturbations.registry import BUILTIN
from vdp_plant.timing import CLOCKS
from vdp_plant.validation import check, finite_number, one_of, whole_number

from .controllers import PLANTS
from .cpus import parse_cpus

PAPER_DT = 0.01  # the loop's step in the paper (Simulink's fixed step)
BACKENDS = ('dds', 'direct')  # how a run's nodes reach each other (docs/sweeps-and-analysis.md)


class Recorded(NamedTuple):
    """What a bag says of how its run was set: the plant's and the controller's parameters
    from their run info, and how the launcher started it (the bag's vdp.launch)."""

    plant: dict
    controller: dict
    launch: dict


@dataclass(frozen=True)
class RunAxis:
    """One loop variable of a run."""

    axis: Axis  # name, default, help, check, metavar, text, title, size, robustness
    # Where the value lives: 'field' (a RunConfig field of the axis's name), 'controller'
    # (a parameter of the controller node, through RunConfig.params), or a function that
    # sets a RunConfig from the value (an axis relative to the case).
    holder: str | Callable[[Any, Any], None] = 'field'
    controllers: tuple | None = None  # the controllers it means something for; None: all
    option: bool = True  # a `vdp run` option and a launch argument
    choices: tuple | None = None  # for the command line's help and completion
    # The value a bag records, or None where the run is nominal on this axis.
    recorded: Callable[[Recorded], Any] | None = None
    # The size on the robustness figures relative to the case, where the case sets the scale.
    relative: Callable[[Any, Any], float] | None = None
    relative_name: str = ''  # the label of that relative size ('model_mu/mu')
    timing: bool = False  # it changes how a run meets the wall clock, not the loop
    perturbation: str = ''  # the perturbation it sets (vdp_plant.perturbations), if any

    @property
    def name(self) -> str:
        return self.axis.name

    @property
    def option_name(self) -> str:
        return '--' + self.name.replace('_', '-')

    def parse(self, value: Any) -> Any:
        return self.axis.parse(value)

    def size(self, case, variant: dict) -> float:
        """Its size in a run of `case` whose recorded variant is `variant`."""
        if self.relative:
            return self.relative(case, variant)
        value = variant.get(self.name)
        return float(self.axis.size(self.parse(value)) if self.axis.size else value) \
            if value is not None else 0.0


def _recorded(where: str, name: str, nominal: Any) -> Callable[[Recorded], Any]:
    """The value `name` of what a bag records `where` ('plant', 'controller', 'launch'),
    None where it is `nominal`."""
    def recorded(run: Recorded):
        value = getattr(run, where).get(name, nominal)
        return None if value == nominal else value
    return recorded


def _perturbation_value(name: str, cls: type) -> Callable[[Recorded], Any]:
    """A perturbation's axis as a bag records it: its value where the perturbation was
    active (noise_seed with a nonzero noise_std, not alone), as its text."""
    axis = dict((a.name, a) for a in cls.declared_axes())[name]

    def recorded(run: Recorded):
        if not cls.from_settings(run.plant).active:
            return None
        return axis.text(cls.axes_from_settings(run.plant)[name])
    return recorded


def parse_bool(name: str, value: Any) -> bool:
    """A yes/no value: true/false (YAML's and the command line's), 1/0."""
    text = str(value).lower()
    if text not in ('true', 'false', '1', '0'):
        raise ParameterError(f'{name}: must be true or false, got {value!r}')
    return text in ('true', '1')


def model_ratio(case, variant: dict) -> float:
    return float(variant.get('model_mu', case.mu)) / case.mu if case.mu else 1.0


def limit_ratio(case, variant: dict) -> float:
    """The force limit over the case's peak feed-forward force; 0 for no limit."""
    limit = float(variant.get('force_limit', 0.0))
    return limit / peak_feedforward_force(case.mu, case.lam) if limit else 0.0


def _set_model_mu_ratio(config, ratio):
    config.model_mu = ratio * config.mu


def _set_force_limit_ratio(config, ratio):
    config.force_limit = ratio * peak_feedforward_force(config.mu, config.lam)


def _model_mu(run: Recorded):
    value = run.controller.get('mu', run.plant['mu'])
    return None if value == run.plant['mu'] else value


def _composed(run: Recorded):
    # Whether it ran composed counts on the wall clock alone: in lockstep it changes
    # nothing but the wall time.
    wall = run.plant.get('clock', 'lockstep') == 'wall'
    return True if wall and run.launch.get('composed', False) else None


def _positive(name):
    return lambda value: check(name, value)


def _whole(name):
    return lambda value: whole_number(name, value)


def _nonnegative(name):
    return lambda value: finite_number(name, value, nonnegative=True)


# The axes beside the perturbations', in the order a recorded variant lists them after the
# perturbations: the loop's step, the controllers' model and settings, then the timing
# study's (docs/real-time.md).
_LOOP_AXES = (
    RunAxis(Axis('dt', PAPER_DT, 'loop step in s (default 0.01)', _positive('dt')),
            recorded=_recorded('plant', 'dt', PAPER_DT)),
    RunAxis(Axis('model_mu', None, "the controller's model of mu (default: the plant's --mu)",
                 _positive('model_mu'), title="controller's model mu / plant's mu",
                 robustness=True),
            recorded=_model_mu, relative=model_ratio, relative_name='model_mu/mu'),
    RunAxis(Axis('model_mu_ratio', 1.0, "the controller's model of mu over the plant's",
                 _positive('model_mu_ratio')), holder=_set_model_mu_ratio, option=False),
    RunAxis(Axis('force_limit_ratio', 0.0, 'the force limit over the largest force the '
                 "case's nominal feed-forward needs", _positive('force_limit_ratio')),
            holder=_set_force_limit_ratio, option=False),
    RunAxis(Axis('gains', GAINS['gains'].default, GAINS['gains'].description,
                 lambda value: one_of('gains', str(value), GAIN_SETS)),
            controllers=('fb', 'c', 'pidoc'), choices=GAIN_SETS,
            recorded=_recorded('controller', 'gains', GAINS['gains'].default)),
    RunAxis(Axis('mode', PIDOC['mode'].default, PIDOC['mode'].description,
                 lambda value: one_of('mode', str(value), MODES)),
            holder='controller', controllers=('pidoc',), option=False,
            recorded=_recorded('controller', 'mode', PIDOC['mode'].default)),
    RunAxis(Axis('policy', DPC['policy'].default, DPC['policy'].description,
                 lambda value: one_of('policy', str(value), POLICIES)),
            holder='controller', controllers=('dpc',), option=False,
            recorded=_recorded('controller', 'policy', DPC['policy'].default)),
    RunAxis(Axis('clock', 'lockstep', 'lockstep (each step waits for its command, default) or '
                 'wall (a step every dt / real-time factor of wall time, holding the newest '
                 'command that has arrived; latencies and late steps are recorded)',
                 lambda value: one_of('clock', str(value), CLOCKS)),
            choices=CLOCKS, recorded=_recorded('plant', 'clock', 'lockstep'), timing=True),
    RunAxis(Axis('real_time_factor', 1.0, 'on the wall clock, simulated seconds per wall '
                 'second (default 1; 10 runs ten times faster than real time)',
                 _positive('real_time_factor')),
            recorded=_recorded('plant', 'real_time_factor', 1.0), timing=True),
    RunAxis(Axis('step_delay', 0.0, "the controller's injected compute time a step, s",
                 _nonnegative('step_delay')),
            holder='controller', option=False, recorded=_recorded('controller', 'step_delay', 0.0),
            timing=True),
    # The backend changes nothing in the bag but its vdp.launch (a direct bag equals the
    # DDS bag message for message): not a variant, so a direct study makes the paper's
    # tables; a sweep that varies it names its runs by it.
    RunAxis(Axis('backend', 'dds', 'dds (the nodes over DDS, default) or direct (the same '
                 'nodes in one process, their messages delivered without DDS: lockstep '
                 'studies at the loop\'s own cost)',
                 lambda value: one_of('backend', str(value), BACKENDS)),
            choices=BACKENDS),
    RunAxis(Axis('composed', False, 'all nodes in one process on one executor',
                 lambda value: parse_bool('composed', value)),
            recorded=_composed, timing=True),
    RunAxis(Axis('plant', 'python', "python (vdp_plant's node, default) or native (the plant "
                 'in C on rcl, vdp_native: the ideal loop on the wall clock, at a fraction of '
                 "the Python plant's cost)",
                 lambda value: one_of('plant', str(value), tuple(PLANTS))),
            choices=tuple(PLANTS), recorded=_recorded('launch', 'plant', 'python'), timing=True),
    RunAxis(Axis('cpu_load', 0, 'start N busy processes beside the run (default 0)',
                 _whole('cpu_load'), metavar='N'),
            recorded=_recorded('launch', 'cpu_load', 0), timing=True),
    RunAxis(Axis('rt_priority', 0, 'run the plant, the controller and the recorder under '
                 'SCHED_FIFO at priority N (default 0: the normal scheduler)',
                 _whole('rt_priority'), metavar='N'),
            recorded=_recorded('launch', 'rt_priority', 0), timing=True),
    RunAxis(Axis('loop_cpus', '', 'pin the plant and the controller (or the composed '
                 'process) to these CPUs (taskset -c: 1, 0,2 or 2-3) and the recorder to the '
                 "others (default: none pinned)", lambda value: parse_cpus('loop_cpus', value),
                 metavar='CPUS'),
            recorded=_recorded('launch', 'loop_cpus', ''), timing=True),
)
# The perturbations' axes whose size on the robustness figures scales with the case.
_RELATIVE = {'force_limit': (limit_ratio, 'force_limit/F_ff',
                             'force limit / peak feed-forward force (0: none)')}


def _from_perturbation(axis: Axis, cls: type) -> RunAxis:
    relative, relative_name, title = _RELATIVE.get(axis.name, (None, '', axis.title))
    return RunAxis(replace(axis, title=title), recorded=_perturbation_value(axis.name, cls),
                   relative=relative, relative_name=relative_name, perturbation=cls.name)


def _axes(classes) -> dict[str, RunAxis]:
    axes = {axis.name: _from_perturbation(axis, cls)
            for cls in classes for axis in cls.declared_axes()}
    clash = next((a.name for a in _LOOP_AXES if a.name in axes), None)
    if clash:
        raise ParameterError(f'perturbation: the axis {clash!r} of a plugged-in perturbation '
                             'clashes with a loop variable of the same name; rename it')
    return {**axes, **{axis.name: axis for axis in _LOOP_AXES}}


@cache
def run_axes() -> dict[str, RunAxis]:
    """{name: RunAxis} of every loop variable: the perturbations' (built-in, then plugged
    in, found now if they were not yet), then the rest; a recorded variant lists them in
    this order."""
    return _axes(perturbation_classes())


def field_axes() -> list[RunAxis]:
    """The axes held as RunConfig fields: the built-in ones, known without looking for
    plugins (a plugin's are held in RunConfig.perturbations)."""
    return [a for a in _axes(BUILTIN).values() if a.holder == 'field']


def robustness_axes() -> tuple[str, ...]:
    return tuple(name for name, axis in run_axes().items() if axis.axis.robustness)


def sized_axes() -> dict[str, RunAxis]:
    """The axes with a size and a title, for the robustness figures."""
    return {name: axis for name, axis in run_axes().items() if axis.axis.title}


def timing_axes() -> tuple[str, ...]:
    return tuple(name for name, axis in run_axes().items() if axis.timing)
