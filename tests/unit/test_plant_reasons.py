"""The plant's reasons for a stalled or failed step: a hung recorder is named by its late
heartbeat whichever writer's history filled first (docs/faults.md, the recorder row), and
a step that cannot be sent again ends the run with its reason."""

import time
from types import MethodType, SimpleNamespace

import pytest

from vdp_plant.plant_node import EndsRunOnFailedPublish, PlantNode
from vdp_plant.protocol import PROGRESS_PERIOD_S, RCLError
from vdp_plant.timebase import time_grid


def plant(heartbeat_age_s, recorder_ready=True):
    """The plant's state that its reasons read: at step 42 of a 0.01 s grid."""
    node = SimpleNamespace(k=42, grid=time_grid(0.01, 1.0), step_timeout=5.0,
                           recorder_ready=recorder_ready,
                           recorder_seen=time.monotonic() - heartbeat_age_s)
    node.failure_reason = MethodType(PlantNode.failure_reason, node)
    return node


def test_a_stalled_step_names_the_recorder_whose_heartbeat_is_two_periods_late():
    reason = PlantNode.stalled_step(plant(3.0))
    assert reason.startswith('the recorder stopped answering: no heartbeat from it for 3 s, '
                             'and no command from the controller for step 42 t=0.42 within '
                             '5 s; last step done: 41'), reason


def test_a_stalled_step_with_the_heartbeat_on_time_names_the_controller():
    for node in (plant(PROGRESS_PERIOD_S), plant(3.0, recorder_ready=False)):
        assert PlantNode.stalled_step(node) == ('no command from the controller for step 42 '
                                                't=0.42 within 5 s; last step done: 41')


def test_a_failed_publish_names_the_recorder_only_where_its_heartbeat_is_late():
    error = RuntimeError('cannot publish data')
    assert PlantNode.publish_failure(plant(3.0), error).startswith(
        'the recorder stopped answering: no heartbeat from it for 3 s, and publishing step 42 '
        'failed (cannot publish data)')
    assert PlantNode.publish_failure(plant(0.1), error).startswith(
        'publishing step 42 failed (cannot publish data): a reader of the state stopped '
        'acknowledging (the recorder, a standby controller or a reader of your own)')


def stalled_plant(handshake_done):
    """A plant whose step has waited past resend_period, whose resend cannot be published
    (the state writer's history is full: the recorder hangs); it notes how the run ends."""
    node = plant(3.0)
    now = time.monotonic()
    node.__dict__.update(status=None, handshake_done=handshake_done, started=now,
                         startup_timeout=30.0, recorder_timeout=60.0, resend_period=0.05,
                         last_progress=now - 0.1, clock=SimpleNamespace(
                             resends_stalled_steps=True), ended=[],
                         take_latched=lambda: None)  # no latched message waits

    def publish_step(resend=False):
        raise RCLError('Failed to publish: cannot publish data')
    node.publish_step = publish_step
    node.end_run = lambda state, reason='': node.ended.append((state, reason))
    node.publish_failure = MethodType(PlantNode.publish_failure, node)
    node.failed_publish_guard = EndsRunOnFailedPublish(node)
    return node


@pytest.mark.parametrize('handshake_done', [False, True], ids=['handshake', 'stalled step'])
def test_a_resend_that_cannot_be_published_ends_the_run_with_why(handshake_done):
    """The watchdog's resends, like a step's first send, end the run on a failed publish
    (one raised out of the timer and ended the plant with a traceback, on a clean clone)."""
    node = stalled_plant(handshake_done)
    PlantNode.on_watchdog(node)
    ((state, reason),) = node.ended
    assert state == 'failed'
    assert reason.startswith('the recorder stopped answering: no heartbeat from it for 3 s, '
                             'and publishing step 42 failed (Failed to publish'), reason
