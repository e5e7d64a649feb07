"""Starting and supervising one run: `run(RunConfig(...))` returns a RunResult."""

from .config import ROLES, RunConfig
from .result import RunResult, read_outcome
from .start import run

__all__ = ['ROLES', 'RunConfig', 'RunResult', 'read_outcome', 'run']
