"""What the nodes of a run announce beside the step messages, and what the bag keeps of it,
as typed records with one to/from-dict each: a node's run info (/vdp/run_info), the plant's
run status (/vdp/run_status), a node's run stats (/vdp/run_stats), and the names under which
the recorder files them in the bag's custom data.  Without rclpy: the nodes, the launcher
and the analysis all read them through here (docs/protocol.md says what each holds)."""

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError
from .topics import CLOCK, CONTROLLER_STEP_TOPICS, STATE

# The bag's custom data (metadata.yaml): {key: JSON}.
STATUS_KEY = 'vdp.status'  # the plant's final run status
RECORDER_KEY = 'vdp.recorder'  # the recorder's summary: complete, counts
LAUNCH_KEY = 'vdp.launch'  # how a timing study's run was started
# How the recorder's log line for a run that never left step 0 begins; what it waited for
# follows (the launcher quotes it: the plant can only say that the recorder did not come).
RECORDER_WAITED = 'the run never started; the recorder waited for '


def info_key(role: str) -> str:
    """Where the bag keeps a role's run info: 'vdp.plant'."""
    return f'vdp.{role}'


def stats_key(role: str) -> str:
    """Where the bag keeps a role's run stats: 'vdp.stats.plant'."""
    return f'vdp.stats.{role}'


# What a reader needs of each role's run info (docs/protocol.md), beyond its role:
# 'parameters.lam' is the key lam of the object parameters.
REQUIRED_KEYS = {'plant': ('parameters', 'parameters.mu'),
                 'controller': ('controller', 'parameters', 'parameters.lam')}


def missing_key(info: Mapping, keys) -> str | None:
    """The first of `keys` ('parameters.lam': a key of a nested object) that `info` lacks."""
    for key in keys:
        head, _, tail = key.partition('.')
        value = info.get(head) if not tail else (info.get(head) or {}).get(tail)
        if value is None:
            return key
    return None


@dataclass(frozen=True)
class RunInfo:
    """A node's announcement: its role, node name, version and effective parameters, and
    what its role adds (`extra`: a controller's name and resolved gains, the plant's steps
    and published topics, the recorder's bag)."""

    role: str
    node: str = ''
    version: str = ''
    parameters: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, payload: Mapping) -> 'RunInfo':
        """The run info of a JSON object; ParameterError naming the first key a reader needs
        and it lacks: "the controller's run info lacks 'controller' (...)"."""
        role = payload.get('role', '?')
        key = missing_key(payload, REQUIRED_KEYS.get(role, ()))
        if key:
            raise ParameterError(f"the {role}'s run info lacks {key!r} (docs/protocol.md says "
                                 'what a run info holds)')
        known = {'role', 'node', 'version', 'parameters'}
        return cls(role, payload.get('node', ''), payload.get('version', ''),
                   dict(payload.get('parameters') or {}),
                   {k: v for k, v in payload.items() if k not in known})

    def to_dict(self) -> dict[str, Any]:
        return {'role': self.role, 'node': self.node, 'version': self.version,
                'parameters': self.parameters, **self.extra}

    @property
    def controller(self) -> str:
        """A controller's name ('c'), as tables label it."""
        return self.extra.get('controller', '')

    @property
    def topics(self) -> tuple[str, ...]:
        """The step topics beyond the loop's that the node says it publishes."""
        return tuple(self.extra.get('topics', ()))


@dataclass(frozen=True)
class RunStatus:
    """The plant's word on how the run went: 'finished', 'failed' or 'diverged' after
    `steps` states up to `t`, with the reason; on the wall clock the number of commands that
    came."""

    state: str
    steps: int = 0
    t: float = 0.0
    reason: str = ''
    commands: int | None = None

    @classmethod
    def from_dict(cls, payload: Mapping) -> 'RunStatus':
        return cls(str(payload.get('state', '')), int(payload.get('steps', 0)),
                   float(payload.get('t', 0.0)), str(payload.get('reason', '')),
                   None if payload.get('commands') is None else int(payload['commands']))

    def to_dict(self) -> dict[str, Any]:
        payload = {'state': self.state, 'steps': self.steps, 't': self.t, 'reason': self.reason}
        return payload if self.commands is None else {**payload, 'commands': self.commands}

    @property
    def answered(self) -> int:
        """How many states were answered: on the wall clock the commands that came."""
        return self.steps if self.commands is None else self.commands

    def expected_messages(self, topic: str, lost_last_command: bool = False) -> int:
        """How many messages of the step topic `topic` a whole bag of this run holds: one a
        state, but a run that did not finish may end before the command of its last state,
        and on the wall clock the commands after the last one that came never will.  With
        `lost_last_command`, a failed run's controller topics may lack one more: a
        controller that died or stopped between its writer's two deliveries of a command
        gave it to the plant, which applied it, and never to the recorder."""
        if topic in (CLOCK, STATE):
            return self.steps
        enough = self.steps if self.state == 'finished' else self.steps - 1
        if topic not in CONTROLLER_STEP_TOPICS:
            return enough
        return min(enough, self.answered) - (lost_last_command and self.state == 'failed')


@dataclass(frozen=True)
class RunStats:
    """A node's wall-clock timings of a run, sent once at its end: kept out of the recorded
    messages (they would make two runs of the same loop differ), filed under stats_key."""

    role: str
    node: str = ''
    clock_ns: int = 0
    values: dict = field(default_factory=dict)  # loop_wall_s, compute_s, steps, ...

    @classmethod
    def from_dict(cls, payload: Mapping) -> 'RunStats':
        known = {'role', 'node', 'clock_ns'}
        return cls(payload.get('role', '?'), payload.get('node', ''),
                   int(payload.get('clock_ns', 0)),
                   {k: v for k, v in payload.items() if k not in known})

    def to_dict(self) -> dict[str, Any]:
        return {'role': self.role, 'node': self.node, 'clock_ns': self.clock_ns, **self.values}


@dataclass(frozen=True)
class RecorderSummary:
    """The recorder's word on its bag, filed under RECORDER_KEY when it closes it: whether it
    holds every step the final status promised, and the messages of each topic."""

    complete: bool
    counts: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, payload: Mapping) -> 'RecorderSummary':
        return cls(bool(payload.get('complete', False)), dict(payload.get('counts') or {}))

    def to_dict(self) -> dict[str, Any]:
        return {'complete': self.complete, 'counts': self.counts}
