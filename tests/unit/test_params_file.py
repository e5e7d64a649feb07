"""A parameter file is checked before anything starts: YAML, nodes, parameters, types."""

from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory

from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.params_file import check_params_file, node_sections
from vdp_plant.errors import ParameterError
from vdp_plant.topics import controller_node

PAPER = sorted((Path(get_package_share_directory('vdp_bringup')) / 'config').glob('*.yaml'))

BAD = [
    ('/plant:\n  ros__parameters:\n    mu: 1.0\n   dt: [\n', 'at line 4: expected <block end>'),
    ('/plant:\n  ros__parameters:\n    mu: 1.0\n/plnt:\n  ros__parameters:\n    mu: 1.0\n',
     "line 4: unknown node '/plnt'; the nodes are ampc_controller, c_controller"),
    ('/plant:\n  ros__parameters:\n    mu: 1.0\n    step_timout: 2.0\n',
     "line 4: 'step_timout' is not a parameter of /plant"),
    # 1 for a double is read as 1.0 (the run gets a typed copy); a word is no double
    ('/plant:\n  ros__parameters:\n    mu: fast\n',
     "line 3: /plant mu: must be a double, got 'fast' (str)"),
    ('/plant:\n  ros__parameters:\n    delay_steps: 1.5\n',
     'line 3: /plant delay_steps: must be a integer, got 1.5 (float)'),
    ('/c_controller:\n  ros__parameters:\n    q: [1.0, yes]\n',
     'line 3: /c_controller q: must be a list of double'),
    ('/**:\n  ros__parameters:\n    mu: 2.0\n', "line 3: 'mu' is not a parameter of /**"),
    ('/plant:\n  mu: 1.0\n', 'line 1: /plant must hold ros__parameters, a mapping'),
    ('- 1\n- 2\n', 'must map node names to ros__parameters'),
]


@pytest.mark.parametrize('text, message', BAD)
def test_a_bad_parameter_file_is_one_line_naming_the_file_and_the_line(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError) as error:
        check_params_file(path)
    assert str(error.value).startswith(f'params_file: {path}')
    assert message in str(error.value) and '\n' not in str(error.value)


@pytest.mark.parametrize('path', PAPER, ids=lambda p: p.stem)
def test_the_shipped_parameter_files_pass(path):
    check_params_file(path)


def test_wildcards_and_sim_time_pass(tmp_path):
    path = tmp_path / 'ok.yaml'
    path.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n'
                    'plant:\n  ros__parameters:\n    mu: 2.0\n    noise_seed: 3\n')
    check_params_file(path)


@pytest.mark.parametrize('controller, told', [
    ('mpc', {'measurement_noise': 0.05}),
    ('ampc', {'delay_steps': 2, 'force_limit': 300.0, 'measurement_noise': 0.05}),
    ('c', {})])
def test_a_controller_that_plans_for_the_loop_is_told_it_unless_its_parameters_say(
        controller, told):

    config = RunConfig(bag='b', controller=controller, noise_std=0.05, delay_steps=2,
                       force_limit=300.0)
    section = node_sections(config)[controller_node(controller)]
    names = ('delay_steps', 'force_limit', 'measurement_noise')
    assert {name: section[name] for name in names if name in section} == told
    config.params = {'controller': {'measurement_noise': 0.2}}
    if told:
        assert node_sections(config)[controller_node(controller)]['measurement_noise'] == 0.2
