"""argparse types built on the parameter checks, so that a command line refuses bad
input with the same one-line reason as a node: 'argument --mu: must be >= 0, got -1'."""

import argparse
from collections.abc import Callable
from typing import Any

from .errors import ParameterError
from .validation import check, finite_number


def argument_type(name: str, parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """An argparse type from `parse`, which raises ParameterError('name: why') on bad text:
    argparse then prints 'argument --name: why'."""
    def checked(text):
        try:
            return parse(text)
        except ParameterError as error:
            raise argparse.ArgumentTypeError(str(error).split(': ', 1)[1]) from None
    checked.__name__ = name  # argparse names the type in its messages
    return checked


def run_parameter(name: str) -> Callable[[str], float]:
    """The argparse type of one of a run's numeric parameters, by its rule."""
    return argument_type(name, lambda text: check(name, text))


def number(name: str, **constraints: bool) -> Callable[[str], float]:
    return argument_type(name, lambda text: finite_number(name, text, **constraints))


def whole_number(name: str, minimum: int = 1, multiple_of: int = 1) -> Callable[[str], int]:
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or value % multiple_of:
            multiple = f' and a multiple of {multiple_of}' if multiple_of > 1 else ''
            raise argparse.ArgumentTypeError(
                f'must be a whole number >= {minimum}{multiple}, got {text!r}')
        return value
    parse.__name__ = name
    return parse
