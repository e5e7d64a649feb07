"""Compiled twins of the loop's plain functions: the same Python source, compiled by numba.

A twin is made from a function's own code object, with the module functions it calls
replaced by their twins, so it does the same float operations in the same order; numba
compiles without fast-math (no reordering, no fused multiply-add) and calls the C
library's sin and cos as CPython's math module does.  So a twin gives the same bits
(tests/ros/test_compiled_steps.py holds it), and no law or dynamics is written twice.

numba is imported when a twin is first made (0.4-0.6 s), and each twin compiled at its
first call (~1 s for a loop): worth it where thousands of steps follow, as in the graph
workers of a large study on the direct backend (compiled_steps.py).
"""

import types


def twin(function, **callees):
    """`function` compiled in nopython mode, its global names in `callees` (the module
    functions it calls) bound to their twins."""
    import numba
    names = {**function.__globals__, **callees}
    source = types.FunctionType(function.__code__, names, function.__name__,
                                function.__defaults__, function.__closure__)
    return numba.njit(source)


def twins(*functions) -> dict:
    """{name: twin} of `functions`, each twin calling the twins of the others it calls."""
    by_name = {function.__name__: function for function in functions}
    made = {}

    def make(name):
        if name not in made:
            function = by_name[name]
            made[name] = twin(function, **{callee: make(callee)
                                           for callee in function.__code__.co_names
                                           if callee in by_name and callee != name})
        return made[name]
    for name in by_name:
        make(name)
    return made
