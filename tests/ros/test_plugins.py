"""A controller from outside the repository: scaffolded with `vdp new-controller` into a
temporary folder, built with colcon in an overlay on top of ros_ws/install, then run,
swept beside built-ins, analysed and launched exactly like a built-in."""

import csv

import numpy as np
import pytest

from helpers import (
    ROOT,
    assert_switches_to_and_back,
    build_overlay,
    local_cluster,
    scaffolded_overlay,
    shell,
)
from vdp_bringup.analysis.records import read_run
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


@pytest.fixture(scope='module')
def overlay(tmp_path_factory):
    """A workspace outside the repository with the scaffolded `pd` controller, built."""
    return scaffolded_overlay(tmp_path_factory.mktemp('overlay'), 'new-controller', 'pd')


def test_the_scaffolded_controller_runs_and_its_bag_is_its_law(overlay, tmp_path):
    bag = tmp_path / 'pd'
    done = shell(f'vdp run --controller pd --t-end 5 --param controller.kp=16.0 --bag {bag}',
                 [overlay])
    assert done.returncode == 0 and done.stdout.startswith('finished: 501 steps'), \
        done.stdout + done.stderr
    record = read_run(bag)
    info = record.run_info['controller']
    assert info['controller'] == 'pd' and info['node'] == '/pd_controller'
    assert info['parameters']['kp'] == 16.0 and info['parameters']['kd'] == 10.0
    law = load_law_from(overlay)(mu=1.0, lam=5.0, kp=16.0, kd=10.0)
    direct = simulate(law.force, time_grid(0.01, 5.0), 1.0, 1.0, 0.0)
    for name in ('x', 'v', 'force'):  # bit for bit, as for the built-ins
        assert np.array_equal(getattr(record, name), np.array(getattr(direct, name))), name
    # Its own stats() reach the bag with the node's timings.
    from vdp_plant.bag import custom_data
    stats = custom_data(bag)['vdp.stats.controller']
    assert stats['law_steps'] == stats['steps'] == 501


def load_law_from(overlay):
    """The PdLaw class from the overlay's sources (not on this process's path)."""
    import importlib.util
    path = overlay / 'src' / 'pd_controller' / 'pd_controller' / 'law.py'
    spec = importlib.util.spec_from_file_location('pd_law_under_test', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.PdLaw


def test_the_scaffolds_own_test_passes_the_contract_check(overlay):
    """The package's test (it runs `vdp check-controller pd`), as its author runs it."""
    done = shell(f'cd {overlay} && python -m pytest -q -p no:cacheprovider '
                 'src/pd_controller/test', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    assert '1 passed' in done.stdout


def test_a_bad_value_of_its_own_parameter_is_refused_with_its_line(overlay, tmp_path):
    done = shell(f'vdp run --controller pd --param controller.kd=-1.0 --bag {tmp_path / "b"}',
                 [overlay])
    assert done.returncode == 2
    assert done.stdout.strip().endswith('(controller exited with code 2: error: kp, kd: must '
                                        'be >= 0, got 25.0, -1.0)'), done.stdout
    assert not (tmp_path / 'b').exists()


def test_a_sweep_with_two_built_ins_reports_it_in_every_table(overlay, tmp_path):
    runs, report = tmp_path / 'runs', tmp_path / 'report'
    done = shell(f'vdp sweep --mu 1,2 --lam 5 --controllers ff,c,pd --t-end 25 --out {runs} '
                 f'--quiet && vdp analyze {runs} --out {report}', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    with open(runs / 'index.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert sorted(r['name'] for r in rows if r['controller'] == 'pd') == \
        ['pd_mu1_lam5', 'pd_mu2_lam5']
    assert {r['status'] for r in rows} == {'finished'}
    with open(report / 'robust_metrics.csv', newline='') as stream:
        metrics = list(csv.DictReader(stream))
    assert {m['controller'] for m in metrics} == {'FF', 'C', 'PD'}
    assert all(m['converged'] == 'yes' for m in metrics if m['controller'] == 'PD')
    assert '| PD |' in (report / 'report.md').read_text()


def test_a_run_switches_to_it_and_back(overlay, tmp_path):
    assert_switches_to_and_back(overlay, tmp_path / 'switched', 'pd', 'pd_controller')


def test_a_cluster_whose_workers_have_the_overlay_sweeps_it(overlay, tmp_path):
    """A Dask scheduler and worker started in shells with the overlay sourced; the client's
    sweep of C and pd gets both bags back."""
    with local_cluster(tmp_path, [overlay]) as address:
        runs = tmp_path / 'runs'
        done = shell(f'vdp sweep --mu 1 --lam 5 --controllers c,pd --t-end 2 --scheduler '
                     f'{address} --out {runs} --quiet', [overlay])
        assert done.returncode == 0, done.stdout + done.stderr
        assert read_run(runs / 'pd_mu1_lam5').run_info['controller']['controller'] == 'pd'
        local = tmp_path / 'local'
        assert shell(f'vdp run --controller pd --t-end 2 --composed --bag {local}',
                     [overlay]).returncode == 0
        assert np.array_equal(read_run(runs / 'pd_mu1_lam5').force, read_run(local).force)


def test_the_launch_file_and_composed_mode_take_it(overlay, tmp_path):
    from helpers import ros2_command
    composed = shell(f'vdp run --controller pd --t-end 2 --composed --bag {tmp_path / "c"}',
                     [overlay])
    assert composed.returncode == 0, composed.stdout + composed.stderr
    ros2 = ros2_command(ROOT)
    if ros2 is None:
        pytest.skip('no ros2 command: ../shared/ros2-tools is absent (a clone of its own)')
    bag = tmp_path / 'launched'
    launched = shell(f'ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST {ros2} launch '
                     f'vdp_bringup vdp.launch.py controller:=pd t_end:=2.0 bag:={bag}',
                     [overlay], timeout=120)
    assert launched.returncode == 0, launched.stdout[-2000:] + launched.stderr[-2000:]
    assert read_run(bag).counts['/vdp/state'] == 201
    assert read_run(bag).run_info['controller']['controller'] == 'pd'
    assert np.array_equal(read_run(bag).force, read_run(tmp_path / 'c').force)


def test_a_name_taken_twice_is_refused_naming_both_packages(overlay, tmp_path):
    """Another package declaring `pd`, and one declaring `c`, a built-in: every command is
    refused with one line naming the packages, before anything runs."""
    clashes = tmp_path / 'clashes'
    for scaffold, name in (('otherpd', 'pd'), ('myc', 'c'), ('broken', 'broken')):
        made = shell(f'vdp new-controller {scaffold} --out {clashes / "src"}')
        assert made.returncode == 0, made.stderr
        setup = clashes / 'src' / f'{scaffold}_controller' / 'setup.py'
        setup.write_text(setup.read_text().replace(f"'{scaffold} = ", f"'{name} = "))
    law = clashes / 'src' / 'broken_controller' / 'broken_controller' / 'law.py'
    law.write_text('import a_module_nobody_has\n' + law.read_text())
    build_overlay(clashes)
    done = shell(f'vdp run --controller ff --bag {tmp_path / "b"}', [overlay, clashes])
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "vdp run: error: controller: the plugin 'c' of package myc_controller clashes with "
        "the built-in 'c' of vdp_controllers; rename the plugin"), done.stderr
    done = shell('python -c "from vdp_bringup.controllers import PLUGIN_PROBLEMS; '
                 'print(*PLUGIN_PROBLEMS, sep=chr(10))"', [overlay, clashes])
    assert done.stdout.strip().splitlines() == [
        "controller: the plugin 'c' of package myc_controller clashes with the built-in 'c' "
        'of vdp_controllers; rename the plugin',
        "controller: the plugin 'pd' is declared by two packages, otherpd_controller and "
        'pd_controller; rename one',
        "controller: the plugin 'broken' of package broken_controller cannot be loaded "
        "(broken_controller.law:BrokenLaw): ModuleNotFoundError: No module named "
        "'a_module_nobody_has'"], done.stdout + done.stderr
    assert not (tmp_path / 'b').exists()


def test_new_controller_refuses_a_bad_or_taken_name(tmp_path):
    for name, says in (('Pd', "name: must be a lower-case Python name"),
                       ('c', "name: 'c' is taken by the controller of package vdp_controllers")):
        done = shell(f'vdp new-controller {name} --out {tmp_path}')
        assert done.returncode == 2 and says in done.stderr, done.stderr
    assert not any(tmp_path.iterdir())
