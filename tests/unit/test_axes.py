"""The one table of loop variables (vdp_bringup/axes.py): every axis set on a RunConfig
reaches the node it belongs to and is read back from the parameters a bag records as the
same variant; values are checked by their axis; the command line, the sweep and the
parameter files are derived from it."""

import argparse
import math

import pytest
from axis_samples import SAMPLES

from vdp_bringup.axes import run_axes
from vdp_bringup.cli.run import add_arguments, config_from
from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.params_file import node_parameter_types, write_params_files
from vdp_bringup.study import apply_variant, recorded_variant
from vdp_plant.errors import ParameterError


def launch_info(config):
    params = config.node_parameters()
    launch = params['recorder'].get('launch')
    return params, (__import__('json').loads(launch) if launch else {})


def test_every_axis_has_a_sample_here():
    assert set(SAMPLES) == set(run_axes())


@pytest.mark.parametrize('axis', sorted(SAMPLES))
def test_every_axis_set_on_a_run_is_read_back_as_its_variant(axis):
    controller, value, want = SAMPLES[axis]
    config = apply_variant(RunConfig(bag='b', controller=controller), ((axis, value),))
    params, launch = launch_info(config)
    assert recorded_variant(params['plant'], params['controller'], launch) == want


@pytest.mark.parametrize('axis', sorted(a for a in SAMPLES if run_axes()[a].perturbation))
def test_what_the_plant_announces_of_its_perturbations_is_the_same_variant(axis):
    """The plant announces its active perturbations (its run info's `perturbations`), so
    that a reader without a plugged-in one installed reads the same variant."""
    from vdp_plant.perturbations import Perturbations
    controller, value, want = SAMPLES[axis]
    config = apply_variant(RunConfig(bag='b', controller=controller), ((axis, value),))
    params, launch = launch_info(config)
    announced = Perturbations.from_settings(params['plant']).variant()
    assert announced == want
    assert recorded_variant(params['plant'], params['controller'], launch, announced) == want


@pytest.mark.parametrize('axis', sorted(SAMPLES))
def test_a_nominal_run_records_no_variant_on_any_axis(axis):
    controller = SAMPLES[axis][0]
    params, launch = launch_info(RunConfig(bag='b', controller=controller))
    assert recorded_variant(params['plant'], params['controller'], launch) == {}


@pytest.mark.parametrize('axis, value, message', [
    ('noise_std', '-1', "noise_std: must be >= 0, got '-1'"),
    ('quantization', 'fine', "quantization: must be a finite number, got 'fine'"),
    ('delay_steps', '1.5', "delay_steps: must be a whole number >= 0, got '1.5'"),
    ('gains', 'best', "gains: must be one of cooper2017, lqr, manual, got 'best'"),
    ('disturbance', 'kick:1', 'disturbance: must be KIND:AMPLITUDE'),
    ('composed', 'maybe', "composed: must be true or false, got 'maybe'")])
def test_a_bad_value_is_refused_by_its_axis_in_one_line(axis, value, message):
    with pytest.raises(ParameterError, match=f'^{message}'):
        apply_variant(RunConfig(bag='b'), ((axis, value),))


def parsed(argv):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return config_from(parser.parse_args([*argv, '--bag', 'b']))


def test_every_option_axis_is_a_vdp_run_option_that_sets_the_same_field():
    options = [a for a in run_axes().values() if a.option]
    assert {a.name for a in options} >= {'noise_std', 'quantization', 'disturbance', 'clock'}
    config = parsed(['--quantization', '0.01', '--noise-std', '0.1', '--disturbance',
                     'sine:2:1:3', '--composed', '--model-mu', '0.8'])
    assert (config.quantization, config.noise_std, config.composed, config.model_mu) == \
        (0.01, 0.1, True, 0.8)
    assert config.disturbance == ('sine', 2.0, 1.0, 3.0)
    assert parsed([]).model_mu is None


def test_the_plant_gets_every_perturbation_setting_typed_as_it_declares_it():
    plant = RunConfig(bag='b', quantization=0.01, force_limit=40).node_parameters()['plant']
    types = node_parameter_types()['plant']
    for name in ('noise_std', 'noise_seed', 'quantization', 'delay_steps', 'force_limit',
                 'disturbance', 'disturbance_amplitude'):
        assert name in types and name in plant
    assert plant['quantization'] == 0.01
    assert plant['force_limit'] == 40.0 and type(plant['force_limit']) is float


def test_a_param_or_a_parameter_file_value_is_read_with_the_declared_type(tmp_path):
    """--param plant.force_limit=40 means 40.0 (ROS alone would refuse an integer for a
    double), and so does 40 in a parameter file: the run gets typed copies."""
    import yaml
    user = tmp_path / 'mine.yaml'
    user.write_text('/plant:\n  ros__parameters:\n    force_limit: 40\n    delay_steps: 2.0\n'
                    '/ff_controller:\n  ros__parameters:\n    lam: 3\n')
    config = RunConfig(bag=str(tmp_path / 'b'), params={'plant': {'force_limit': 30}},
                       params_files=(str(user),))
    config.validated()  # the file is accepted
    ours, copy = write_params_files(tmp_path, config)
    plant = yaml.safe_load(open(ours))['/plant']['ros__parameters']
    assert plant['force_limit'] == 30.0 and type(plant['force_limit']) is float
    typed = yaml.safe_load(open(copy))
    assert typed['/plant']['ros__parameters'] == {'force_limit': 40.0, 'delay_steps': 2}
    assert type(typed['/ff_controller']['ros__parameters']['lam']) is float


def test_plugins_are_looked_for_when_first_asked_not_on_import():
    """Importing the command line, the launcher, the sweep and the analysis finds no plugin
    (an overlay's broken plugin must not break an import); building the command line
    does, once."""
    import subprocess
    import sys
    code = ('import vdp_bringup.cli, vdp_bringup.sweep, vdp_bringup.analysis.report, '
            'vdp_bringup.launcher, vdp_bringup.cluster\n'
            'from vdp_bringup.controllers import _registry\n'
            'from vdp_plant.perturbations.registry import _discovered\n'
            'print(_registry.cache_info().currsize, _discovered.cache_info().currsize)\n'
            'vdp_bringup.cli.build_parser()\n'
            'print(_registry.cache_info().currsize, _discovered.cache_info().currsize)\n')
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.split() == ['0', '0', '1', '1']


def test_an_announced_variant_reads_back_in_the_order_the_perturbations_apply():
    """A run info's JSON has its keys sorted; the variant lists the perturbations as they
    apply (as the labels of the report have them), one not installed here last."""
    plant = {'mu': 1.0}
    announced = {'delay_steps': 2, 'mine': 0.3, 'noise_seed': 0, 'noise_std': 0.05}
    assert list(recorded_variant(plant, {'mu': 0.7}, {}, announced)) == [
        'noise_std', 'noise_seed', 'delay_steps', 'mine', 'model_mu']


def test_a_perturbations_key_must_be_a_plugged_in_perturbations_axis():
    """RunConfig.perturbations holds the plugged-in perturbations' axes only: a built-in's
    (a field) or another variable given there would be ignored, so it is refused."""
    for name in ('noise_std', 'dt', 'friction'):
        with pytest.raises(ParameterError, match=f"^perturbations: must be one of .*got '{name}'$"):
            RunConfig(bag='b', perturbations={name: 0.1}).validated()


@pytest.mark.parametrize('mu, lam', [(1.0, 5.0), (3.0, 3.0), (2.0, 0.5)])
def test_force_limit_ratio_is_a_multiple_of_the_cases_peak_feedforward_force(mu, lam):
    """docs/robustness.md: N times the largest |F| the nominal feed-forward needs.  Along
    x_d = L sin t that force is -mu L cos t (1 - L^2 sin^2 t); its largest size is mu L at
    sin t = 0 or, where L > 1, mu L (L^2 u^2 - 1) sqrt(1 - u^2) at u^2 = (1 + 2 L^2) / 3 L^2
    (where its derivative in u = sin t vanishes): 32 sqrt 2 N at mu 1, L 5."""
    u2 = (1 + 2 * lam**2) / (3 * lam**2)
    peak = mu * lam * max(1.0, (lam**2 * u2 - 1) * math.sqrt(1 - u2) if lam > 1 else 0.0)
    config = apply_variant(RunConfig(bag='b', controller='c', mu=mu, lam=lam),
                           (('force_limit_ratio', '1.5'),))
    # rel 1e-5: laws.peak_feedforward_force samples one period at 2,001 points
    assert config.force_limit == pytest.approx(1.5 * peak, rel=1e-5)
