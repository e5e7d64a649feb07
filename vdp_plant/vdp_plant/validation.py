"""Checks of user-supplied parameters, shared by the nodes and the command line.

Every failure is a ParameterError whose text is one line naming the parameter
and what is allowed, so that a node or the CLI can print it and exit 2.
`RULES` holds, once, what each of a run's numeric parameters allows; the nodes, the
launcher and the command line all check through `check()`.
"""

import math
from collections.abc import Collection
from numbers import Real
from typing import Any

from .errors import ParameterError

# What each numeric parameter of a run allows (keyword arguments of finite_number).
RULES: dict[str, dict[str, bool]] = {
    'mu': {'nonnegative': True},
    'model_mu': {'nonnegative': True},
    'lam': {'positive': True},
    't_end': {'positive': True},
    'dt': {'positive': True},
    'x0': {},
    'v0': {},
    'noise_std': {'nonnegative': True},
    'force_limit': {'nonnegative': True},  # 0: no limit
    'model_mu_ratio': {'positive': True},
    'force_limit_ratio': {'positive': True},
    'real_time_factor': {'positive': True},  # on the wall clock, simulated s per wall s
}


def finite_number(name: str, value: Any, *, positive: bool = False,
                  nonnegative: bool = False) -> float:
    """`value` as a float, refusing non-numbers, NaN, infinities and bad signs."""
    if isinstance(value, bool) or not isinstance(value, (Real, str)):
        raise ParameterError(f'{name}: must be a finite number, got {value!r}')
    try:
        number = float(value)
    except ValueError:
        raise ParameterError(f'{name}: must be a finite number, got {value!r}') from None
    if not math.isfinite(number):
        raise ParameterError(f'{name}: must be a finite number, got {value!r}')
    if positive and number <= 0.0:
        raise ParameterError(f'{name}: must be > 0, got {value!r}')
    if nonnegative and number < 0.0:
        raise ParameterError(f'{name}: must be >= 0, got {value!r}')
    return number


def whole_number(name: str, value: Any, minimum: int = 0) -> int:
    """`value` as an int, refusing fractions (2.0 is 2, 1.5 is refused), non-numbers and
    values below `minimum`."""
    number = finite_number(name, value)
    if number != int(number) or number < minimum:
        raise ParameterError(f'{name}: must be a whole number >= {minimum}, got {value!r}')
    return int(number)


def check(name: str, value: Any) -> float:
    """`value` of the run parameter `name` as a float, by that parameter's rule."""
    return finite_number(name, value, **RULES[name])


def one_of(name: str, value: Any, allowed: Collection) -> Any:
    """`value` if it is among `allowed`."""
    if value not in allowed:
        raise ParameterError(
            f"{name}: must be one of {', '.join(map(str, allowed))}, got {value!r}")
    return value
