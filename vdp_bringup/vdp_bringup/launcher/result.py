"""How a run went: its RunResult, from the processes' exit codes, their logs and the bag."""

import re
import shutil
from dataclasses import dataclass, field, replace
from pathlib import Path

from vdp_plant.bag import bag_metadata, custom_data, salvageable_messages
from vdp_plant.run_info import (
    RECORDER_KEY,
    RECORDER_WAITED,
    STATUS_KEY,
    RecorderSummary,
    RunStatus,
    stats_key,
)
from vdp_plant.timing import timing_line
from vdp_plant.topics import FINAL_STATES, STATE

from ..analysis.metrics import RunMetrics
from ..analysis.runs import analyzed_or_problem


@dataclass
class RunResult:
    status: str  # 'finished', 'failed', 'diverged', 'refused' (bad input) or 'interrupted'
    reason: str
    steps: int
    wall_s: float
    bag: str
    returncodes: dict
    logs: dict = field(repr=False, default_factory=dict)
    peak_rss_mb: dict = field(default_factory=dict)  # per process, as last seen in /proc
    # What went wrong without changing the verdict (a peer stopped after its bag was whole).
    warnings: list = field(default_factory=list)
    stacks: str | None = None  # the folder of the logs and stack dumps of a process that hung
    timing: dict = field(default_factory=dict)  # on the wall clock: the plant's summary
    # From its bag, where the run finished or diverged (measured): a sweep's index columns
    metrics: RunMetrics | None = None

    @property
    def ok(self) -> bool:
        return self.status == 'finished'

    def summary(self) -> str:
        line = f'{self.status}: {self.steps} steps in {self.wall_s:.2f} s, bag {self.bag}'
        notes = [self.reason] if self.reason else []
        if self.timing:
            notes.append(timing_line(self.timing))
        notes += [f'warning: {warning}' for warning in self.warnings]
        if self.stacks:
            notes.append(f'stacks in {self.stacks}')
        return f"{line} ({'; '.join(notes)})" if notes else line


def measured(result: RunResult, metrics: dict | str | None = None) -> RunResult:
    """`result` with the metrics of its bag where the run finished or diverged, computed
    where the run ran (a persistent graph's worker, which read them into `metrics`, or
    why it could not; a sweep's thread; a cluster's worker); a bag that cannot be
    analysed says why in the warnings."""
    if result.status not in ('finished', 'diverged') or result.metrics is not None:
        return result
    analyzed = metrics if metrics is not None else analyzed_or_problem(result.bag)
    if isinstance(analyzed, dict):
        return replace(result, metrics=RunMetrics.from_dict(analyzed))
    if isinstance(analyzed, str):
        return replace(result, warnings=[*result.warnings, f'no metrics: {analyzed}'])
    return replace(result, metrics=analyzed.metrics)


def logs_folder(bag) -> Path:
    """Where a run whose process hung keeps its logs and stack dumps: BAG.logs beside it."""
    return Path(f'{bag}.logs')


def wall_clock_timing(custom: dict) -> dict:
    """The plant's timing summary of a wall-clock run, from its bag's custom data; {} if
    none."""
    stats = custom.get(stats_key('plant')) or {}
    return stats if 'latency_p50_s' in stats else {}


def bag_outcome(bag: str, metadata: dict | None = None) -> tuple[dict, int]:
    """(custom data, state count) from a bag's metadata (`metadata`, if read already);
    ({}, 0) for a missing or broken bag."""
    try:
        metadata = metadata if metadata is not None else bag_metadata(bag)
        custom = custom_data(bag, metadata)
        states = [t for t in metadata['topics_with_message_count']
                  if t['topic_metadata']['name'] == STATE]
    except (OSError, KeyError, TypeError, ValueError):  # a missing or broken bag is reported
        return {}, 0
    return custom, states[0]['message_count'] if states else 0


def read_outcome(bag: str) -> tuple[dict | None, dict | None, int]:
    """(status dict, recorder dict, state count) from a bag's metadata; None where absent."""
    custom, states = bag_outcome(bag)
    return custom.get(STATUS_KEY), custom.get(RECORDER_KEY), states


ERROR_LEVELS = ('[ERROR]', '[FATAL]')
STEPS_DONE = re.compile(r'(\d+) steps done')


def last_error_line(log: str) -> str:
    """The last line of a node's log that reports a problem: ERROR or worse, a node's
    one-line refusal ('error: ...'), or the line that ends a Python traceback, else the
    last WARN; '' if there is none (an INFO line is no reason)."""
    errors, warnings, in_traceback = [], [], False
    for line in log.splitlines():
        if line.startswith('Traceback (most recent call last)'):
            in_traceback = True
        elif in_traceback and line.strip() and not line[0].isspace():
            errors.append(line.strip())
            in_traceback = False
        elif line.startswith('error: ') or any(level in line for level in ERROR_LEVELS):
            errors.append(line.split(']: ', 1)[-1].strip())
        elif '[WARN]' in line:
            warnings.append(line.split(']: ', 1)[-1].strip())
    return (errors or warnings or [''])[-1]


def recorder_waited(log: str) -> str:
    """The recorder's line on what it waited for in a run that never started, without
    the bag it removed; '' if it has none."""
    lines = [line.split(']: ', 1)[-1] for line in log.splitlines() if RECORDER_WAITED in line]
    return lines[-1].rsplit('; removed ', 1)[0].strip() if lines else ''


def plant_steps(logs: dict[str, str]) -> int | None:
    """The steps the plant says it completed, from its log: where the bag has no status."""
    found = STEPS_DONE.findall(logs.get('plant', '') or logs.get('composed', ''))
    return int(found[-1]) if found else None


def plant_account(log: str) -> str:
    """The plant's own last word on the run: its line with the steps it did ('failed with
    N steps done: ...', 'stopped before the end of the run: N steps done'), else its last
    error (a traceback while it is stopped is noise beside that count)."""
    counted = [line.split(']: ', 1)[-1].strip() for line in log.splitlines()
               if STEPS_DONE.search(line)]
    return counted[-1] if counted else last_error_line(log)


def culprit_reason(culprit, code, status, logs):
    """Why the run failed, told from the role that failed first."""
    if status and status.get('state') != 'finished':
        return f"{status['state']}: {status.get('reason', '')} ({culprit} exited with " \
               f'code {code})'
    said = last_error_line(logs.get(culprit, '') or logs.get('composed', ''))
    reason = f'{culprit} exited with code {code}' + (f': {said}' if said else '')
    plant_said = plant_account(logs.get('plant', ''))
    if status is None and culprit != 'plant' and code != 2 and plant_said:
        reason = f'plant: {plant_said}; {reason}'  # the bag has no status: the plant's account
    return reason


def whole(status, recorder) -> bool:
    """Whether a bag is whole: the recorder closed it complete, with the plant's final
    status."""
    return bool(status and RunStatus.from_dict(status).state in FINAL_STATES and recorder
                and RecorderSummary.from_dict(recorder).complete)


def outcome(config, processes, logs, culprit, interrupted, wall, timeout, stuck=frozenset(),
            stacks=None, bag_facts=None):
    """The RunResult of a run; `stuck`, the roles of the processes stopped for outliving their
    time; `bag_facts`, bag_outcome(config.bag) where its metadata was read already (a
    persistent graph's worker reads it for the metrics).  A whole bag keeps the plant's
    verdict whatever had to be stopped after it was written: those stops become warnings."""
    codes = {role: proc.returncode for role, proc in processes.items()}
    returncodes = codes  # those that tell the verdict
    custom, steps = bag_facts if bag_facts is not None else bag_outcome(config.bag)
    status, recorder = custom.get(STATUS_KEY), custom.get(RECORDER_KEY)
    if status is None:  # no finalized bag: the plant's own count
        steps = plant_steps(logs) or steps
    warnings = []
    if not interrupted and stuck and whole(status, recorder) and \
            (culprit is None or culprit == 'timeout' or culprit in stuck):
        warnings = [f'{role} did not exit after its bag was whole and was stopped'
                    for role in sorted(stuck)]
        culprit = None
        returncodes = {role: code for role, code in codes.items() if role not in stuck}
    state, reason = 'failed', ''
    if interrupted:
        state, reason = 'interrupted', 'stopped by Ctrl-C or SIGTERM'
    elif culprit == 'timeout':
        reason = f'the run did not end within its {timeout:g} s limit'
    elif culprit is not None:
        if returncodes.get(culprit) == 2:
            state = 'refused'  # a node rejected its configuration
        reason = culprit_reason(culprit, returncodes.get(culprit), status, logs)
        if culprit == 'recorder' and status is None and Path(config.bag).exists():
            reason += f'; the bag was not finalized: {salvageable_messages(config.bag)} ' \
                      'messages are readable from its MCAP, up to the last complete chunk'
    elif status is None:
        # The plant says why (a run that never left step 0: its bag was removed), with what
        # the recorder waited for; or else the recorder does.
        recorder_log = logs.get('recorder', logs.get('composed', ''))
        reason = last_error_line(logs.get('plant', '')) or 'the bag has no run status: ' + \
            last_error_line(recorder_log)
        waited = recorder_waited(recorder_log)
        if waited and waited not in reason:  # not where the recorder's line is the reason
            reason += f'; {waited}'
    elif status['state'] != 'finished':
        state, reason = status['state'], status.get('reason', '')
    elif not (recorder and recorder.get('complete')):
        reason = 'the bag is incomplete: ' + last_error_line(
            logs.get('recorder', logs.get('composed', '')))
    elif any(returncodes.values()):
        bad = next(role for role, code in returncodes.items() if code)
        reason = f'{bad} exited with code {returncodes[bad]}: {last_error_line(logs[bad])}'
    else:
        state = 'finished'
    if state == 'refused':
        # A node refused its configuration: the run never started.  The recorder may have
        # made the bag before the refusal stopped it (it starts alongside, or first in a
        # composed graph), and then had no chance to remove it.
        shutil.rmtree(config.bag, ignore_errors=True)
    return RunResult(state, reason, steps, wall, str(config.bag), codes, logs,
                     warnings=warnings, stacks=stacks,
                     timing=wall_clock_timing(custom) if state == 'finished' else {})
