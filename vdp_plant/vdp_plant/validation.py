"""Checks of user-supplied parameters, shared by the nodes and the command line.

Every failure is a ParameterError whose text is one line naming the parameter
and what is allowed, so that a node or the CLI can print it and exit 2.
"""

import math
from numbers import Real


class ParameterError(ValueError):
    """A parameter value that is not allowed; str() is the one-line message."""


def finite_number(name, value, *, positive=False, nonnegative=False):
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


def one_of(name, value, allowed):
    """`value` if it is among `allowed`."""
    if value not in allowed:
        raise ParameterError(
            f"{name}: must be one of {', '.join(map(str, allowed))}, got {value!r}")
    return value
