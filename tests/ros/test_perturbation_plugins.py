"""A perturbation from outside the repository: scaffolded with `vdp new-perturbation` into a
temporary folder, built with colcon in an overlay on top of ros_ws/install, then run, swept
as an axis on persistent graphs and on a Dask cluster, set from a parameter file and the
launch file, and reported, exactly like a built-in perturbation."""

import csv

import numpy as np
import pytest

from helpers import ROOT, build_overlay, local_cluster, scaffolded_overlay, shell
from skips import skip
from vdp_bringup.analysis.records import read_run
from vdp_bringup.analysis.runs import analyze_bag
from vdp_bringup.launcher.domains import domain_lease


@pytest.fixture(scope='module')
def overlay(tmp_path_factory):
    """A workspace outside the repository with the scaffolded `bias` perturbation, built."""
    return scaffolded_overlay(tmp_path_factory.mktemp('overlay'), 'new-perturbation', 'bias')


def test_the_scaffolds_own_test_holds_its_bag_to_the_direct_loop(overlay):
    """The package's test (its DDS bag against the loop computed directly, bit for bit), as
    its author runs it."""
    done = shell(f'cd {overlay} && python -m pytest -q -p no:cacheprovider '
                 'src/bias_perturbation/test', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    assert '1 passed' in done.stdout


def test_a_sweep_varies_it_on_persistent_graphs_and_the_report_shows_it(overlay, tmp_path):
    runs, report = tmp_path / 'runs', tmp_path / 'report'
    done = shell(f'vdp sweep --mu 1 --lam 5 --controllers ff,c --vary bias=0,0.2 --t-end 25 '
                 f'--out {runs} --quiet && vdp analyze {runs} --out {report}', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    with open(runs / 'index.csv', newline='') as stream:
        names = sorted(row['name'] for row in csv.DictReader(stream))
    assert names == ['c_mu1_lam5_bias0', 'c_mu1_lam5_bias0.2', 'ff_mu1_lam5_bias0',
                     'ff_mu1_lam5_bias0.2']
    assert analyze_bag(runs / 'c_mu1_lam5_bias0.2').variant == {'bias': 0.2}
    assert analyze_bag(runs / 'c_mu1_lam5_bias0').variant == {}  # zero: the ideal loop
    biased = read_run(runs / 'c_mu1_lam5_bias0.2')
    assert np.allclose(biased.x_measured - biased.x, 0.2, atol=1e-12)  # the true state too
    with open(report / 'robustness.csv', newline='') as stream:
        variants = sorted((r['controller'], r['variant']) for r in csv.DictReader(stream))
    assert variants == [('C', 'bias=0.2'), ('C', 'nominal'), ('FF', 'bias=0.2'),
                        ('FF', 'nominal')]
    assert (report / 'robustness.png').exists()  # its axis has a title: a size
    assert (report / 'robustness_map_bias.png').exists()  # and is a robustness axis
    with open(report / 'converged_share.csv', newline='') as stream:
        assert [r['perturbation'] for r in csv.DictReader(stream)] == ['nominal', 'bias=0.2']


def test_a_parameter_file_and_the_launch_file_set_it(overlay, tmp_path):
    from helpers import ros2_command
    params = tmp_path / 'bias.yaml'
    params.write_text('/plant:\n  ros__parameters:\n    bias: 0.2\n')
    by_file = tmp_path / 'file'
    done = shell(f'vdp run --controller c --t-end 2 --params-file {params} --bag {by_file}',
                 [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    assert analyze_bag(by_file).variant == {'bias': 0.2}
    ros2 = ros2_command(ROOT)
    if ros2 is None:
        skip('ros2-tools')
    launched = tmp_path / 'launched'
    with domain_lease() as domain:  # `ros2 launch` takes no lease: this test holds it
        done = shell(f'ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST {ros2} '
                     f'launch vdp_bringup vdp.launch.py controller:=c t_end:=2.0 bias:=0.2 '
                     f'bag:={launched}', [overlay], timeout=120)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert np.array_equal(read_run(launched).force, read_run(by_file).force)


def test_a_cluster_whose_workers_have_the_overlay_sweeps_it(overlay, tmp_path):
    with local_cluster(tmp_path, [overlay]) as address:
        runs = tmp_path / 'runs'
        done = shell(f'vdp sweep --mu 1 --lam 5 --controllers c --vary bias=0.2 --t-end 2 '
                     f'--scheduler {address} --out {runs} --quiet', [overlay])
        assert done.returncode == 0, done.stdout + done.stderr
    local = tmp_path / 'local'
    assert shell(f'vdp run --controller c --t-end 2 --bias 0.2 --bag {local}',
                 [overlay]).returncode == 0
    assert np.array_equal(read_run(runs / 'c_mu1_lam5_bias0.2').force, read_run(local).force)


def test_names_that_clash_are_refused_in_one_line(overlay, tmp_path):
    """A plugin named as a built-in perturbation, one whose setting is a built-in's, and
    one that does not load: every command is refused with one line, before anything runs."""
    clashes = tmp_path / 'clashes'
    for scaffold in ('noise', 'seed', 'broken'):
        made = shell(f'vdp new-perturbation {scaffold}x --out {clashes / "src"}')
        assert made.returncode == 0, made.stderr
    source = clashes / 'src' / 'noisex_perturbation' / 'setup.py'
    source.write_text(source.read_text().replace("'noisex = ", "'noise = "))
    module = clashes / 'src' / 'noisex_perturbation' / 'noisex_perturbation' / 'perturbation.py'
    module.write_text(module.read_text().replace("name = 'noisex'", "name = 'noise'"))
    seed = clashes / 'src' / 'seedx_perturbation' / 'seedx_perturbation' / 'perturbation.py'
    seed.write_text(seed.read_text().replace("Setting('seedx'", "Setting('noise_seed'"))
    broken = clashes / 'src' / 'brokenx_perturbation' / 'brokenx_perturbation' / 'perturbation.py'
    broken.write_text('import a_module_nobody_has\n' + broken.read_text())
    build_overlay(clashes)
    done = shell(f'vdp run --controller c --bag {tmp_path / "b"}', [overlay, clashes])
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == (
        "vdp run: error: perturbation: the plugin 'noise' of package noisex_perturbation "
        "clashes with the built-in 'noise' of vdp_plant; rename the plugin"), done.stderr
    done = shell('python -c "from vdp_plant.perturbations.registry import _discovered; '
                 'print(*_discovered()[1], sep=chr(10))"', [overlay, clashes])
    assert done.stdout.strip().splitlines() == [
        "perturbation: the plugin 'noise' of package noisex_perturbation clashes with the "
        "built-in 'noise' of vdp_plant; rename the plugin",
        "perturbation: the plugin 'brokenx' of package brokenx_perturbation cannot be loaded "
        "(brokenx_perturbation.perturbation:Brokenx): ModuleNotFoundError: No module named "
        "'a_module_nobody_has'",
        "perturbation: the plugin 'seedx': its setting 'noise_seed' clashes with that of the "
        "perturbation 'noise'; rename it"], done.stdout + done.stderr
    assert not (tmp_path / 'b').exists()


def test_new_perturbation_refuses_a_bad_or_taken_name(tmp_path):
    for name, says in (('Bias', 'name: must be a lower-case Python name'),
                       ('noise', "name: 'noise' is taken by the perturbation of package "
                        'vdp_plant'),
                       ('dt', "name: 'dt' is taken by the perturbation of package vdp_bringup")):
        done = shell(f'vdp new-perturbation {name} --out {tmp_path}')
        assert done.returncode == 2 and says in done.stderr, done.stderr
    assert not any(tmp_path.iterdir())
