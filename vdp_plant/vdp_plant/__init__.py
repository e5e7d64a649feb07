"""The van der Pol plant, the loop protocol, recording and the run launcher."""

__version__ = '0.1.0'
