"""Controllers side by side, one active at a time, switched at a step boundary: scheduled
in the run, or at run time through the plant's parameter service."""

import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import recorder_progress, slowed_node
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.switch import switch_controller
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.errors import ParameterError
from vdp_plant.timebase import time_grid

FF = make_control_law('ff', 5.0, 1.0)
C = make_control_law('c', 5.0, 1.0, resolve_gains('cooper2017', 1.0))


def test_scheduled_switch_from_ff_to_c_at_t_20(bag_path):
    config = RunConfig(bag=bag_path(), controller='ff', switch_at=((20.0, 'c'),))
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    assert len(record.t) == 5001 and record.counts['/vdp/command'] == 5001
    assert record.active == ['ff_controller'] * 2000 + ['c_controller'] * 3001
    want = simulate(lambda t, x, v: FF(t, x, v) if t < 20.0 - 1e-12 else C(t, x, v),
                    time_grid(0.01, 50.0), 1.0)
    assert np.array_equal(record.x, np.array(want.x))  # bit for bit
    assert np.array_equal(record.force, np.array(want.force))


def test_switch_at_run_time_through_the_plant(bag_path, tmp_path, monkeypatch):
    domain = 150 + os.getpid() % 40
    # FF slowed (10 s at least), to leave time for a refused switch before the real one;
    # C, once switched to, ends the run's 2,500 steps at full speed.
    config = RunConfig(bag=bag_path(), controller='ff', standby=('c',), t_end=25.0,
                       domain_id=domain,
                       params_files=(slowed_node(tmp_path, 'ff_controller', 0.004),))
    results = []
    with recorder_progress(domain) as recorded:
        thread = threading.Thread(target=lambda: results.append(run(config)))
        thread.start()
        deadline = time.monotonic() + 60
        while recorded() <= 0:  # step 0 left: both controllers have announced themselves
            assert time.monotonic() < deadline and thread.is_alive()
            time.sleep(0.1)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    # A typo is refused by the plant through the parameter service, and vdp switch says
    # why with exit 2; the run goes on with the controller it had.
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    typo = subprocess.run([str(vdp), 'switch', 'cc', '--timeout', '10'], capture_output=True,
                          text=True, timeout=60)
    assert typo.returncode == 2, typo.stderr
    assert typo.stderr.strip() == (
        "vdp switch: error: controller: /plant refused the switch: active_controller: 'cc' is "
        'not a controller of this run; it has c_controller, ff_controller')
    assert switch_controller('c', timeout=10.0) == 'c_controller'
    thread.join()
    assert results[0].ok, results[0].summary()
    record = read_run(config.bag)
    k = record.active.index('c_controller')
    assert 0 < k < 2500
    assert record.active == ['ff_controller'] * k + ['c_controller'] * (2501 - k)
    laws = {'ff_controller': FF, 'c_controller': C}
    recomputed = [laws[a](t, x, v) for a, t, x, v in
                  zip(record.active, record.t, record.x, record.v)]
    assert np.array_equal(record.force, np.array(recomputed))  # no step lost or doubled


def test_switching_refusals(bag_path, tmp_path):
    with pytest.raises(ParameterError, match='switch_at: switching to or from pidoc'):
        RunConfig(bag=bag_path(), controller='ff', switch_at=((1.0, 'pidoc'),)).validated()
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    env = dict(os.environ, ROS_DOMAIN_ID='199', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run([str(vdp), 'switch', 'fb', '--timeout', '1'], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1  # a failure at run time, not bad input
    assert 'plant: no node /plant answers in this ROS domain within 1 s' in result.stderr
