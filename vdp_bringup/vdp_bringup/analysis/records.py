"""One recorded run as numpy arrays, read from its bag: what the analysis works on."""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdp_plant.actuator import applied_forces
from vdp_plant.bag import custom_data
from vdp_plant.bag_columns import read_columns
from vdp_plant.errors import ParameterError
from vdp_plant.run_info import (
    LAUNCH_KEY,
    REQUIRED_KEYS,
    RunInfo,
    RunStats,
    RunStatus,
    stats_key,
)
from vdp_plant.timebase import NS_PER_S
from vdp_plant.timing import TIMING_FIELDS
from vdp_plant.topics import (
    COMMAND,
    DESIRED,
    MU_ESTIMATE,
    REFERENCE,
    RUN_INFO,
    RUN_STATUS,
    STATE,
    STATE_ACTIVE,
    STATE_EFFORT,
    STATE_V,
    STATE_X,
    TIMING,
    TRUE_STATE,
)


@dataclass
class RunRecord:
    """One recorded run as arrays, aligned on the state stamps."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray  # commanded
    applied: np.ndarray  # what the actuator applied over the step from each state
    xd: np.ndarray
    vd: np.ndarray
    ad: np.ndarray
    xp: np.ndarray  # the PIDOC network's trajectory (/vdp/reference); NaN for other controllers
    vp: np.ndarray
    ap: np.ndarray
    mu_estimate: np.ndarray  # the adaptive MPC's estimate of mu at each step; NaN for others
    x_measured: np.ndarray  # what the controller saw: x and v plus sensor noise, if any
    v_measured: np.ndarray
    active: list  # the controller node that was to answer each state ('' = any)
    run_info: dict
    status: dict
    counts: dict
    custom: dict  # the bag's custom data (recorder's completeness, the nodes' timings)
    # On the wall clock: {TIMING_FIELDS name: values at each state}, of the step before it
    # (timing.py); {} in lockstep
    timing: dict

    @property
    def plant_info(self) -> RunInfo:
        return RunInfo.from_dict(self.run_info.get('plant') or {'role': 'plant'})

    @property
    def controller_info(self) -> RunInfo:
        return RunInfo.from_dict(self.run_info.get('controller') or {'role': 'controller'})

    @property
    def run_status(self) -> RunStatus:
        return RunStatus.from_dict(self.status)

    def stats(self, role: str) -> RunStats:
        """The wall-clock stats the node of `role` sent (empty where it sent none)."""
        return RunStats.from_dict(self.custom.get(stats_key(role)) or {'role': role})

    @property
    def launch(self) -> dict:
        """How a timing study's run was started ({} for any other)."""
        return self.custom.get(LAUNCH_KEY) or {}


STAMP = ('header.stamp.sec', 'header.stamp.nanosec')
POINT = ('points.0.positions.0', 'points.0.velocities.0', 'points.0.accelerations.0')
FIELDS = {STATE: {*STAMP, STATE_X, STATE_V, STATE_EFFORT, STATE_ACTIVE},
          TRUE_STATE: {*STAMP, STATE_X, STATE_V},
          COMMAND: {*STAMP, 'wrench.force.x'},
          DESIRED: {*STAMP, *POINT}, REFERENCE: {*STAMP, *POINT},
          MU_ESTIMATE: {*STAMP, 'position.0'},
          TIMING: {*STAMP, *(f'position.{i}' for i in range(len(TIMING_FIELDS)))}}


def stamps_of(columns: dict) -> np.ndarray:
    return columns['header.stamp.sec'].astype(np.int64) * NS_PER_S + \
        columns['header.stamp.nanosec'].astype(np.int64)


def run_info_gap(run_info: dict) -> str | None:
    """What the analysis needs of the plant's and the controller's run info and a bag
    lacks, as a line naming the key ('the controller's run info lacks 'controller''), or
    None."""
    for role in REQUIRED_KEYS:
        if role not in run_info:
            return f'no run info of the {role}'
        try:
            RunInfo.from_dict(run_info[role])
        except ParameterError as error:
            return str(error)
    return None


def read_run(path: str | Path, metadata: dict | None = None) -> RunRecord:
    """The run recorded in the bag at `path` (its `metadata` from bag_metadata, if read
    already).  Commands and desired values are matched to states by stamp; a step without
    one holds NaN."""
    bag = read_columns(path, FIELDS, {RUN_INFO, RUN_STATUS})
    empty = {name: np.empty(0) for name in FIELDS[STATE]}
    measured = bag.columns.get(STATE, empty)
    # With sensor noise the plant's true state has a topic of its own.
    states = bag.columns.get(TRUE_STATE) or measured
    stamps = stamps_of(states)  # in time order: the bag's

    def aligned(topic, name):
        out = np.full(len(stamps), np.nan)
        if topic in bag.columns:
            wanted = stamps_of(bag.columns[topic])
            # The last state of each stamp (a state is recorded once: the only one).
            rows = np.searchsorted(stamps, wanted, side='right') - 1
            known = (rows >= 0) & (stamps[np.maximum(rows, 0)] == wanted)
            out[rows[known]] = bag.columns[topic][name][known]  # a repeated stamp: the last
        return out

    infos = {}
    for msg in bag.messages.get(RUN_INFO, []):
        info = json.loads(msg.data)
        infos[info.get('role', '?')] = info
    statuses = bag.messages.get(RUN_STATUS, [])
    force = aligned(COMMAND, 'wrench.force.x')
    desired = {f'{key}d': aligned(DESIRED, name) for key, name in zip('xva', POINT)}
    reference = {f'{key}p': aligned(REFERENCE, name) for key, name in zip('xva', POINT)}
    return RunRecord(
        t=stamps.astype(float) / 1e9,
        x=np.asarray(states[STATE_X], dtype=float),
        v=np.asarray(states[STATE_V], dtype=float),
        force=force, applied=applied_over_steps(force, measured, infos), **desired, **reference,
        mu_estimate=aligned(MU_ESTIMATE, 'position.0'),
        x_measured=np.asarray(measured[STATE_X], dtype=float),
        v_measured=np.asarray(measured[STATE_V], dtype=float),
        active=list(measured.get(STATE_ACTIVE, [])),
        run_info=infos,
        status=json.loads(statuses[-1].data) if statuses else {},
        counts=bag.counts,
        custom=custom_data(path, metadata),
        timing={name: aligned(TIMING, f'position.{i}') for i, name in enumerate(TIMING_FIELDS)}
        if TIMING in bag.columns else {})


def applied_over_steps(force: np.ndarray, states: dict, infos: dict) -> np.ndarray:
    """The actuator's force over the step from each state: as the plant recorded it (each
    state's effort is the force over the step before it), and for the last state, which no
    step follows, by the actuator's rule from the commands and the plant's run info (the
    rule alone for a bag from before the effort was recorded)."""
    plant = (infos.get('plant') or {}).get('parameters') or {}
    applied = applied_forces(force, plant.get('delay_steps', 0), plant.get('force_limit', 0.0))
    if STATE_EFFORT in states and len(applied):
        applied[:-1] = np.asarray(states[STATE_EFFORT], dtype=float)[1:]
        if len(applied) > 1 and np.isnan(applied[-1]):
            applied[-1] = applied[-2]  # on the wall clock the last command may not have come
    return applied
