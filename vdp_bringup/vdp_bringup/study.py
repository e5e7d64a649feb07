"""What a study varies, written once for the sweep that runs it and the analysis that
reads it back: the cases (mu, L), the paper's grid, and the variant axes beside them.

The paper's grid is the benchmark (L = 5, mu = 1), L in {1, 3, 5, 7, 9} at mu = 1 and
mu in {1, 3, 5, 7, 9, 10} at L = 5: ten distinct cases, for each controller.  A variant
is the ((axis, value), ...) a run changes from the paper's setting.
"""

from dataclasses import dataclass
from typing import Any

from vdp_controllers.laws import peak_feedforward_force
from vdp_plant.errors import ParameterError
from vdp_plant.perturbations import parse_disturbance
from vdp_plant.timing import CLOCKS
from vdp_plant.validation import check, finite_number, one_of, whole_number

PAPER_LAMS = (1.0, 3.0, 5.0, 7.0, 9.0)
PAPER_MUS = (1.0, 3.0, 5.0, 7.0, 9.0, 10.0)
PAPER_DT = 0.01  # the loop's step in the paper (Simulink's fixed step)

# Axes a sweep can vary beside the case, and the controllers each one means something
# for (None: every controller).
# The ratio axes scale with the case: model_mu_ratio is model_mu / mu, force_limit_ratio
# the force limit over the largest force the case's nominal feed-forward needs.
VARY_FIELDS: dict[str, tuple | None] = {
    'noise_std': None, 'noise_seed': None, 'model_mu': None, 'model_mu_ratio': None,
    'disturbance': None, 'delay_steps': None, 'force_limit': None, 'force_limit_ratio': None,
    'gains': ('fb', 'c', 'pidoc'), 'mode': ('pidoc',), 'policy': ('dpc',),
    # a timing study's (docs/real-time.md)
    'clock': None, 'dt': None, 'real_time_factor': None, 'composed': None, 'step_delay': None,
    'cpu_load': None, 'rt_priority': None}
# The axes that change how a run meets the wall clock, not the loop it computes: a run on
# the wall clock is compared with the lockstep run that differs from it in these alone.
TIMING_AXES = ('clock', 'real_time_factor', 'composed', 'step_delay', 'cpu_load', 'rt_priority')
# The axes with a size, for the robustness figures: the size of a run's recorded variant
# on each, relative to the case where the case sets the scale.
NUMERIC_AXES = {'noise_std': lambda case, v: float(v.get('noise_std', 0.0)),
                'model_mu': lambda case, v: model_ratio(case, v),
                'delay_steps': lambda case, v: float(v.get('delay_steps', 0)),
                'force_limit': lambda case, v: limit_ratio(case, v),
                'disturbance': lambda case, v: float(v['disturbance'].split(':')[1])
                if 'disturbance' in v else 0.0}
AXIS_TITLES = {'noise_std': 'sensor noise std', 'model_mu': "controller's model mu / plant's mu",
               'delay_steps': 'loop delay, steps',
               'force_limit': 'force limit / peak feed-forward force (0: none)',
               'disturbance': 'disturbance amplitude'}


def model_ratio(case: 'Case', variant: dict) -> float:
    return float(variant.get('model_mu', case.mu)) / case.mu if case.mu else 1.0


def limit_ratio(case: 'Case', variant: dict) -> float:
    """The force limit over the case's peak feed-forward force; 0 for no limit."""
    limit = float(variant.get('force_limit', 0.0))
    return limit / peak_feedforward_force(case.mu, case.lam) if limit else 0.0

Variant = tuple[tuple[str, Any], ...]


def axis_values(axis: str, values: list) -> list:
    """The values of a variant axis, with noise_seed's ranges 'A:B' (A, A+1, ..., B-1)
    written out: a Monte Carlo study over seeds is `noise_seed=0:100`."""
    if axis != 'noise_seed':
        return list(values)
    out = []
    for value in values:
        first, sep, end = str(value).partition(':')
        try:
            out += list(range(int(first), int(end))) if sep else [int(first)]
        except ValueError:
            raise ParameterError(f"vary: noise_seed takes whole numbers or ranges A:B, got "
                                 f"{value!r}") from None
    if not out:
        raise ParameterError(f'vary: the noise_seed range {values!r} is empty')
    return out


@dataclass(frozen=True)
class Case:
    mu: float
    lam: float


def paper_cases() -> list[Case]:
    cases = [Case(1.0, lam) for lam in PAPER_LAMS] + [Case(mu, 5.0) for mu in PAPER_MUS]
    return list(dict.fromkeys(cases))  # the benchmark case appears in both series once


def variant_for(controller: str, combo: Variant) -> Variant:
    """The part of a combination of axis values that means something for `controller`."""
    variant = tuple((axis, value) for axis, value in combo
                    if VARY_FIELDS[axis] is None or controller in VARY_FIELDS[axis])
    if controller == 'pidoc' and str(dict(variant).get('mode', 'feedforward')) == 'feedforward':
        variant = tuple(p for p in variant if p[0] != 'gains')  # used in feedback mode only
    return variant


def run_name(controller: str, case: Case, variant: Variant = ()) -> str:
    suffix = ''.join(f'_{axis}{value}' for axis, value in variant).replace(':', '_')
    return f'{controller}_mu{case.mu:g}_lam{case.lam:g}{suffix}'


def apply_variant(config: Any, variant: Variant) -> Any:
    """Set a RunConfig's fields for `variant`; returns the config."""
    for axis, value in variant:
        if axis in ('mode', 'policy'):  # a parameter of the controller node's own
            config.params = {**config.params, 'controller': {
                **config.params.get('controller', {}), axis: str(value)}}
        elif axis == 'disturbance':
            config.disturbance = parse_disturbance(value)
        elif axis == 'gains':
            config.gains = str(value)
        elif axis == 'noise_seed':
            config.noise_seed = int(value)
        elif axis == 'delay_steps':
            config.delay_steps = whole_number('delay_steps', value)
        elif axis == 'step_delay':
            config.params = {**config.params, 'controller': {
                **config.params.get('controller', {}),
                'step_delay': finite_number('step_delay', value, nonnegative=True)}}
        elif axis == 'clock':
            config.clock = one_of('clock', str(value), CLOCKS)
        elif axis == 'composed':
            config.composed = parse_bool('composed', value)
        elif axis in ('cpu_load', 'rt_priority'):
            setattr(config, axis, whole_number(axis, value))
        elif axis == 'model_mu_ratio':
            config.model_mu = check('model_mu_ratio', value) * config.mu
        elif axis == 'force_limit_ratio':
            config.force_limit = check('force_limit_ratio', value) * \
                peak_feedforward_force(config.mu, config.lam)
        else:
            setattr(config, axis, check(axis, value))
    return config


def parse_bool(name: str, value: Any) -> bool:
    """A yes/no axis value: true/false (YAML's and the command line's), 1/0."""
    text = str(value).lower()
    if text not in ('true', 'false', '1', '0'):
        raise ParameterError(f'{name}: must be true or false, got {value!r}')
    return text in ('true', '1')


def recorded_variant(plant: dict, controller: dict, launch: dict | None = None) -> dict[str, Any]:
    """{axis: value} of what a run changes from the paper's setting, from the parameters
    recorded in its run info and how the launcher started it (`launch`, the bag's
    vdp.launch); {} for a nominal run."""
    variant = {}
    if plant.get('noise_std', 0.0):
        variant.update(noise_std=plant['noise_std'], noise_seed=plant.get('noise_seed', 0))
    if plant.get('disturbance', 'none') != 'none' and plant.get('disturbance_amplitude', 0.0):
        variant['disturbance'] = ':'.join(f'{plant[k]:g}' if k != 'disturbance' else plant[k]
                                          for k in ('disturbance', 'disturbance_amplitude',
                                                    'disturbance_start',
                                                    'disturbance_frequency'))
    for key, nominal in (('delay_steps', 0), ('force_limit', 0.0)):
        if plant.get(key, nominal) != nominal:
            variant[key] = plant[key]
    if plant.get('dt', PAPER_DT) != PAPER_DT:
        variant['dt'] = plant['dt']
    if controller.get('mu', plant['mu']) != plant['mu']:
        variant['model_mu'] = controller['mu']
    if controller.get('gains', 'cooper2017') != 'cooper2017':
        variant['gains'] = controller['gains']
    if controller.get('mode', 'feedforward') != 'feedforward':
        variant['mode'] = controller['mode']
    if controller.get('policy', 'conditioned') != 'conditioned':
        variant['policy'] = controller['policy']
    return {**variant, **timing_variant(plant, controller, launch or {})}


def timing_variant(plant: dict, controller: dict, launch: dict) -> dict[str, Any]:
    """The timing axes of a run's variant.  Whether it ran composed counts on the wall clock
    alone: in lockstep it changes nothing but the wall time."""
    variant = {}
    wall = plant.get('clock', 'lockstep') == 'wall'
    if wall:
        variant['clock'] = 'wall'
    for key, value, nominal in (
            ('real_time_factor', plant.get('real_time_factor', 1.0), 1.0),
            ('step_delay', controller.get('step_delay', 0.0), 0.0),
            ('composed', launch.get('composed', False) if wall else False, False),
            ('cpu_load', launch.get('cpu_load', 0), 0),
            ('rt_priority', launch.get('rt_priority', 0), 0)):
        if value != nominal:
            variant[key] = value
    return variant


def variant_label(variant: dict[str, Any]) -> str:
    return ' '.join(f'{k}={v}' for k, v in variant.items() if k != 'noise_seed') or 'nominal'


# The loop's non-idealities, the axes of the robustness map (issue: the robustness frontier).
ROBUSTNESS_AXES = ('model_mu', 'noise_std', 'delay_steps', 'force_limit')
RELATIVE_NAMES = {'model_mu': 'model_mu/mu', 'force_limit': 'force_limit/F_ff'}


def relative_label(case: Case, variant: dict[str, Any]) -> str:
    """A variant's label with the sizes that scale with the case relative to it, so that
    runs of different cases with the same perturbation share it: 'model_mu/mu=0.7
    delay_steps=2'; 'nominal' for none."""
    parts = []
    for axis, value in variant.items():
        if axis == 'noise_seed':
            continue
        if axis in RELATIVE_NAMES:
            value = f'{NUMERIC_AXES[axis](case, variant):.3g}'
        parts.append(f'{RELATIVE_NAMES.get(axis, axis)}={value}')
    return ' '.join(parts) or 'nominal'
