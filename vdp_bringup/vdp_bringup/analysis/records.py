"""One recorded run as numpy arrays, read from its bag: what the analysis works on."""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdp_plant.bag import TopicMessages, read_messages
from vdp_plant.topics import (
    COMMAND,
    DESIRED,
    REFERENCE,
    RUN_INFO,
    RUN_STATUS,
    STATE,
    TRUE_STATE,
    stamp_ns,
)


@dataclass
class RunRecord:
    """One recorded run as arrays, aligned on the state stamps."""

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    force: np.ndarray
    xd: np.ndarray
    vd: np.ndarray
    ad: np.ndarray
    xp: np.ndarray  # the PIDOC network's trajectory (/vdp/reference); NaN for other controllers
    vp: np.ndarray
    ap: np.ndarray
    x_measured: np.ndarray  # what the controller saw: x and v plus sensor noise, if any
    v_measured: np.ndarray
    active: list  # the controller node that was to answer each state ('' = any)
    run_info: dict
    status: dict
    counts: dict
    custom: dict  # the bag's custom data (recorder's completeness, the nodes' timings)


def read_run(path: str | Path) -> RunRecord:
    """The run recorded in the bag at `path`.  Commands and desired values are matched to
    states by stamp; a step without one holds NaN."""
    topics, custom = read_messages(path)
    measured = topics.get(STATE, TopicMessages()).messages
    # With sensor noise the plant's true state has a topic of its own.
    states = topics.get(TRUE_STATE, TopicMessages()).messages or measured
    stamps = [stamp_ns(m.header.stamp) for m in states]
    index = {ns: i for i, ns in enumerate(stamps)}

    def aligned(topic, value):
        out = np.full(len(stamps), np.nan)
        for msg in topics.get(topic, TopicMessages()).messages:
            i = index.get(stamp_ns(msg.header.stamp))
            if i is not None:
                out[i] = value(msg)
        return out

    point = lambda attr: lambda m: getattr(m.points[0], attr)[0]  # noqa: E731
    infos = {}
    for msg in topics.get(RUN_INFO, TopicMessages()).messages:
        info = json.loads(msg.data)
        infos[info.get('role', '?')] = info
    statuses = topics.get(RUN_STATUS, TopicMessages()).messages
    return RunRecord(
        t=np.array(stamps, dtype=float) / 1e9,
        x=np.array([m.position[0] for m in states]),
        v=np.array([m.velocity[0] for m in states]),
        force=aligned(COMMAND, lambda m: m.wrench.force.x),
        xd=aligned(DESIRED, point('positions')),
        vd=aligned(DESIRED, point('velocities')),
        ad=aligned(DESIRED, point('accelerations')),
        xp=aligned(REFERENCE, point('positions')),
        vp=aligned(REFERENCE, point('velocities')),
        ap=aligned(REFERENCE, point('accelerations')),
        x_measured=np.array([m.position[0] for m in measured]),
        v_measured=np.array([m.velocity[0] for m in measured]),
        active=[m.header.frame_id for m in measured],
        run_info=infos,
        status=json.loads(statuses[-1].data) if statuses else {},
        counts={topic: len(entry.messages) for topic, entry in topics.items()},
        custom=custom)
