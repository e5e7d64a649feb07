"""A controller from outside the repository: scaffolded with `vdp new-controller` into a
temporary folder, built with colcon in an overlay on top of ros_ws/install, then run,
swept beside built-ins, analysed and launched exactly like a built-in."""

import csv

import numpy as np
import pytest

from helpers import (
    ROOT,
    assert_same_bag,
    assert_switches_to_and_back,
    build_overlay,
    local_cluster,
    scaffolded_overlay,
    shell,
)
from skips import skip
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher.domains import domain_lease
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

# A second plugin in the same overlay: a parameter of every type docs/plugins.md names,
# and a law that plans with the loop's step (holds_force_over_step: the node passes dt).
TYPED_LAW = '''
from vdp_controllers.laws import desired_trajectory
from vdp_controllers.plugin import ControlLaw, Parameter


class TypedLaw(ControlLaw):
    holds_force_over_step = True
    parameters = {
        'gain': Parameter(4.0, 'a float'),
        'every': Parameter(2, 'an int: a new force every this many steps'),
        'sign': Parameter('plus', "a str: 'plus' or 'minus'"),
        'clip': Parameter(False, 'a bool: the force within +-10 N'),
        'weights': Parameter([1.0, 0.5], 'a list of floats: on the position and velocity errors'),
    }

    def __init__(self, mu, lam, gain, every, sign, clip, weights, dt):
        if sign not in ('plus', 'minus'):
            raise ValueError(f"sign: must be 'plus' or 'minus', got {sign!r}")
        self.lam, self.gain, self.every, self.clip, self.weights = lam, gain, every, clip, weights
        self.sign, self.dt, self.held = 1.0 if sign == 'plus' else -1.0, dt, 0.0

    def force(self, t, x, v):
        if round(t / self.dt) % self.every == 0:
            xd, vd, _ = desired_trajectory(t, self.lam)
            wx, wv = self.weights
            self.held = self.sign * self.gain * (wx * (xd - x) + wv * (vd - v))
            if self.clip:
                self.held = max(-10.0, min(10.0, self.held))
        return self.held
'''


@pytest.fixture(scope='module')
def overlay(tmp_path_factory):
    """A workspace outside the repository with the scaffolded `pd` controller and the
    `typed` one (scaffolded, its law replaced by TYPED_LAW), built once."""
    workspace = tmp_path_factory.mktemp('overlay')
    made = shell(f'vdp new-controller typed --out {workspace / "src"}')
    assert made.returncode == 0, made.stderr
    (workspace / 'src' / 'typed_controller' / 'typed_controller' / 'law.py').write_text(TYPED_LAW)
    return scaffolded_overlay(workspace, 'new-controller', 'pd')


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


def load_law_from(overlay, name='pd'):
    """The law class of plugin `name` from the overlay's sources (not on this process's
    path)."""
    import importlib.util
    path = overlay / 'src' / f'{name}_controller' / f'{name}_controller' / 'law.py'
    spec = importlib.util.spec_from_file_location(f'{name}_law_under_test', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, f'{name.capitalize()}Law')


def test_parameters_of_every_type_and_the_step_reach_the_law(overlay, tmp_path):
    bag = tmp_path / 'typed'
    done = shell(f'vdp run --controller typed --t-end 2 --dt 0.02 --param controller.every=3 '
                 f'--param controller.sign=minus --param controller.clip=true '
                 f'--param "controller.weights=[2.0, 0.25]" --bag {bag}', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    record = read_run(bag)
    parameters = record.run_info['controller']['parameters']
    assert {key: parameters[key] for key in ('gain', 'every', 'sign', 'clip', 'weights', 'dt')} \
        == {'gain': 4.0, 'every': 3, 'sign': 'minus', 'clip': True, 'weights': [2.0, 0.25],
            'dt': 0.02}
    assert (type(parameters['every']), type(parameters['clip'])) == (int, bool)  # as declared
    law = load_law_from(overlay, 'typed')(mu=1.0, lam=5.0, gain=4.0, every=3, sign='minus',
                                          clip=True, weights=[2.0, 0.25], dt=0.02)
    direct = simulate(law.force, time_grid(0.02, 2.0), 1.0, 1.0, 0.0)
    assert np.array_equal(record.force, direct.force) and np.array_equal(record.x, direct.x)
    assert len(set(record.force[:9])) == 3  # held over 3 steps: the node's dt is the loop's
    assert np.max(np.abs(record.force)) == 10.0  # clipped
    refused = shell(f'vdp run --controller typed --param controller.every=1.5 '
                    f'--bag {tmp_path / "b"}', [overlay])
    assert refused.returncode == 2 and refused.stdout.startswith('refused: '), \
        refused.stdout + refused.stderr
    assert "every" in refused.stdout and not (tmp_path / 'b').exists()


def test_on_the_direct_backend_its_bag_is_the_dds_bag(overlay, tmp_path):
    """A plugin's law runs in its node on the direct backend as over DDS, parameters of
    every type and the loop's step with it, under a perturbation."""
    for backend in ('dds', 'direct'):
        done = shell(f'vdp run --controller typed --t-end 2 --param controller.every=3 '
                     f'--param "controller.weights=[2.0, 0.25]" --noise-std 0.05 '
                     f'--backend {backend} --bag {tmp_path / backend}', [overlay])
        assert done.returncode == 0, done.stdout + done.stderr
    assert_same_bag(tmp_path / 'direct', tmp_path / 'dds')


def test_the_scaffolds_own_test_passes_the_contract_check(overlay):
    """The package's test (it runs `vdp check-controller pd`), as its author runs it."""
    done = shell(f'cd {overlay} && python -m pytest -q -p no:cacheprovider '
                 'src/pd_controller/test', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    assert '1 passed' in done.stdout


def test_a_bad_value_of_its_own_parameter_is_refused_with_its_line(overlay, tmp_path):
    done = shell(f'vdp run --controller pd --param controller.kd=-1.0 --bag {tmp_path / "b"}',
                 [overlay])
    assert done.returncode == 2, done.stdout + done.stderr  # once 1, after 33 s: say why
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
        skip('ros2-tools')
    bag = tmp_path / 'launched'
    with domain_lease() as domain:  # `ros2 launch` takes no lease: this test holds it
        launched = shell(f'ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST '
                         f'{ros2} launch vdp_bringup vdp.launch.py controller:=pd t_end:=2.0 '
                         f'bag:={bag}', [overlay], timeout=120)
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
