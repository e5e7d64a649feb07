"""Bad input and run-time failures are told apart by type and by exit code."""

import pytest

from vdp_bringup.cli import main
from vdp_bringup.launcher.executables import executable
from vdp_plant.errors import ParameterError, RunError, VdpError


def test_bad_input_exits_2_and_a_run_time_failure_exits_1():
    assert issubclass(ParameterError, VdpError) and ParameterError.exit_code == 2
    assert issubclass(RunError, VdpError) and RunError.exit_code == 1
    assert not issubclass(RunError, ParameterError)


def test_a_missing_executable_is_a_run_error():
    with pytest.raises(RunError, match="package 'vdp_nothing' not found"):
        executable('vdp_nothing', 'plant')
    with pytest.raises(RunError, match="executable 'nothing' not found in package 'vdp_plant'"):
        executable('vdp_plant', 'nothing')


def test_the_command_line_prints_one_line_and_exits_by_the_kind_of_error(tmp_path, capsys):
    assert main(['analyze', str(tmp_path / 'nowhere')]) == 2
    assert capsys.readouterr().err.strip() == \
        f'vdp analyze: error: runs: {tmp_path / "nowhere"} is not a folder'
