"""What a study varies, written once for the sweep that runs it and the analysis that
reads it back: the cases (mu, L), the paper's grid, and the variant axes beside them.

The paper's grid is the benchmark (L = 5, mu = 1), L in {1, 3, 5, 7, 9} at mu = 1 and
mu in {1, 3, 5, 7, 9, 10} at L = 5: ten distinct cases, for each controller.  A variant
is the ((axis, value), ...) a run changes from the paper's setting.
"""

from dataclasses import dataclass
from typing import Any

from vdp_plant.errors import ParameterError

from .axes import Recorded, run_axes

PAPER_LAMS = (1.0, 3.0, 5.0, 7.0, 9.0)
PAPER_MUS = (1.0, 3.0, 5.0, 7.0, 9.0, 10.0)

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
                    if run_axes()[axis].controllers is None
                    or controller in run_axes()[axis].controllers)
    feedforward = run_axes()['mode'].axis.default  # PIDOC's own, without feedback gains
    if controller == 'pidoc' and str(dict(variant).get('mode', feedforward)) == feedforward:
        variant = tuple(p for p in variant if p[0] != 'gains')  # used in feedback mode only
    return variant


def run_name(controller: str, case: Case, variant: Variant = ()) -> str:
    suffix = ''.join(f'_{axis}{value}' for axis, value in variant).replace(':', '_')
    return f'{controller}_mu{case.mu:g}_lam{case.lam:g}{suffix}'


def apply_variant(config: Any, variant: Variant) -> Any:
    """Set a RunConfig's fields for `variant`, each value checked by its axis; returns the
    config."""
    for axis, value in variant:
        config.set_axis(axis, value)
    return config


def recorded_variant(plant: dict, controller: dict, launch: dict | None = None,
                     perturbations: dict | None = None) -> dict[str, Any]:
    """{axis: value} of what a run changes from the paper's setting, from the parameters
    recorded in its run info and how the launcher started it (`launch`, the bag's
    vdp.launch); {} for a nominal run.  `perturbations` is what the plant announced of its
    active perturbations (its run info's `perturbations`), which a plugged-in one that is
    not installed here is known by; without it (a bag from before), the perturbations'
    axes are read from the plant's parameters."""
    recorded = Recorded(plant, controller, launch or {})
    axes = run_axes()
    if perturbations is not None:
        axes = {name: axis for name, axis in axes.items() if not axis.perturbation}
    values = {name: axis.recorded(recorded) for name, axis in axes.items() if axis.recorded}
    # The announced ones in the order they apply (a run info's JSON has its keys sorted);
    # one not installed here after them.
    order = {name: i for i, name in enumerate(run_axes())}
    announced = sorted((perturbations or {}).items(),
                       key=lambda item: order.get(item[0], len(order)))
    return {**dict(announced),
            **{name: value for name, value in values.items() if value is not None}}


def variant_label(variant: dict[str, Any]) -> str:
    return ' '.join(f'{k}={v}' for k, v in variant.items() if k != 'noise_seed') or 'nominal'


def relative_label(case: Case, variant: dict[str, Any]) -> str:
    """A variant's label with the sizes that scale with the case relative to it, so that
    runs of different cases with the same perturbation share it: 'model_mu/mu=0.7
    delay_steps=2'; 'nominal' for none."""
    parts = []
    for axis, value in variant.items():
        if axis == 'noise_seed':
            continue
        declared = run_axes().get(axis)
        if declared and declared.relative_name:
            value = f'{declared.size(case, variant):.3g}'
            axis = declared.relative_name
        parts.append(f'{axis}={value}')
    return ' '.join(parts) or 'nominal'
