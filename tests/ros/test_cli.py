"""The command line and the installed executables, as a user meets them."""

import os
import subprocess
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix
from mcap.reader import make_reader

from helpers import INTERRUPTIONS, interrupted_vdp_run
from vdp_bringup.analysis.records import read_run
from vdp_plant.bag import custom_data

ROOT = Path(__file__).resolve().parents[2]
VDP = str(ROOT / 'scripts' / 'vdp')


def plain_env():
    """The environment of a plain shell: no venv, no sourced workspace."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'VIRTUAL_ENV', 'COLCON_PREFIX_PATH')
           and not k.startswith('_ROS_WHEELS')}
    env['PATH'] = '/usr/local/bin:/usr/bin:/bin'
    return env


def vdp(*args, timeout=120):
    return subprocess.run([VDP, *args], capture_output=True, text=True, timeout=timeout,
                          env=plain_env())


def test_vdp_runs_from_a_plain_shell_and_prints_one_summary_line(tmp_path):
    result = vdp('run', '--controller', 'fb', '--t-end', '2', '--bag', str(tmp_path / 'b'))
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('finished: 201 steps in ')
    assert result.stdout.count('\n') == 1 and str(tmp_path / 'b') in result.stdout
    assert read_run(tmp_path / 'b').counts['/vdp/state'] == 201


@pytest.mark.parametrize('args, message', [
    (['--mu', 'abc'], "argument --mu: must be a finite number, got 'abc'"),
    (['--lam', '-1'], "argument --lam: must be > 0, got '-1'"),
    (['--dt', '0.03', '--t-end', '1'], 'dt: must divide t_end into a whole number of steps'),
    (['--controller', 'pid'], "argument --controller: invalid choice: 'pid'"),
    (['--param', 'planet.mu=1.0'], 'must be NODE.NAME=VALUE with NODE one of plant'),
    (['--compression', 'gzip'], "argument --compression: invalid choice: 'gzip'"),
    (['--delay-steps', '1.5'], "argument --delay-steps: must be a whole number >= 0, got '1.5'"),
    (['--force-limit', '-2'], "argument --force-limit: must be >= 0, got '-2'"),
])
def test_bad_input_is_one_line_naming_the_parameter_and_exit_2(tmp_path, args, message):
    result = vdp('run', *args, '--bag', str(tmp_path / 'b'))
    assert result.returncode == 2
    assert message in result.stderr
    assert result.stderr.strip().splitlines()[-1].count(message) == 1
    assert not (tmp_path / 'b').exists()


@pytest.mark.parametrize('mode', [[], ['--composed']], ids=['separate', 'composed'])
def test_unknown_node_parameter_is_refused_by_the_node_and_no_bag_is_left(tmp_path, mode):
    """Composed, the recorder makes the bag before the plant refuses; separate, it may
    have made it by then: either way the refused run leaves none."""
    result = vdp('run', *mode, '--param', 'plant.step_timout=2.0', '--bag', str(tmp_path / 'b'))
    assert result.returncode == 2
    assert 'step_timout: not a parameter of plant' in result.stdout
    assert not (tmp_path / 'b').exists()


def test_a_bad_recorder_parameter_is_refused_by_the_recorder_with_no_bag_to_salvage(tmp_path):
    result = vdp('run', '--param', 'recorder.compression=gzip', '--bag', str(tmp_path / 'b'))
    assert result.returncode == 2
    assert result.stdout.strip().endswith(
        "(recorder exited with code 2: error: compression: must be one of zstd, lz4, none, "
        "got 'gzip')"), result.stdout
    assert not (tmp_path / 'b').exists()


def test_existing_bag_is_refused_unless_overwrite(tmp_path):
    bag = str(tmp_path / 'b')
    assert vdp('run', '--t-end', '0.5', '--bag', bag).returncode == 0
    before = read_run(bag).counts
    refused = vdp('run', '--t-end', '1', '--bag', bag)
    assert refused.returncode == 2 and 'exists already' in refused.stderr
    assert read_run(bag).counts == before
    assert vdp('run', '--t-end', '1', '--bag', bag, '--overwrite').returncode == 0
    assert read_run(bag).counts['/vdp/state'] == 101


@pytest.mark.parametrize('package, name', [('vdp_plant', 'plant'), ('vdp_plant', 'recorder'),
                                           ('vdp_bringup', 'composed'), ('vdp_bringup', 'vdp'),
                                           ('vdp_bringup', 'worker'),
                                           ('vdp_controllers', 'ff'), ('vdp_controllers', 'fb'),
                                           ('vdp_controllers', 'c'), ('vdp_controllers', 'mpc'),
                                           ('vdp_pidoc', 'pidoc'), ('vdp_dpc', 'dpc')])
def test_executables_are_where_ros2_run_looks(package, name):
    path = Path(get_package_prefix(package), 'lib', package, name)
    assert os.access(path, os.X_OK)
    assert Path(get_package_prefix(package), 'share', 'ament_index', 'resource_index',
                'packages', package).exists()


def test_plant_honours_ros_args_and_names_the_missing_peers():
    exe = Path(get_package_prefix('vdp_plant'), 'lib', 'vdp_plant', 'plant')
    env = dict(os.environ, ROS_DOMAIN_ID='150', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    started = time.monotonic()
    result = subprocess.run([str(exe), '--ros-args', '-r', '__node:=lonely_plant',
                             '-p', 'startup_timeout:=0.5'],
                            capture_output=True, text=True, timeout=30, env=env)
    assert result.returncode == 1
    assert time.monotonic() - started < 15
    assert '[lonely_plant]' in result.stderr
    assert 'no peers after 0.5 s: missing controller (no command for t=0, no run info with ' \
        'role controller, no /vdp/desired for t=0) and recorder (no run info)' in result.stderr


@pytest.mark.parametrize('how', sorted(INTERRUPTIONS))
def test_ctrl_c_or_sigterm_stops_every_process_and_leaves_a_readable_bag(tmp_path, how):
    bag = tmp_path / 'b'
    proc, out, err = interrupted_vdp_run(VDP, bag, ['--t-end', '1000'], how, plain_env())
    assert proc.returncode == 130, out + err
    assert out.startswith('interrupted: ')
    record = read_run(bag)
    assert 0 < record.counts['/vdp/state'] < 100001
    assert custom_data(bag)['vdp.recorder']['complete'] is False  # closed, marked so
    left = subprocess.run(['pgrep', '-f', str(bag)], capture_output=True, text=True).stdout
    assert left == ''


def test_missing_checkpoint_grid_with_unknown_key_and_empty_analysis_exit_2(tmp_path):
    result = vdp('run', '--controller', 'pidoc', '--param',
                 f'controller.checkpoint={tmp_path}/none.pt', '--bag', str(tmp_path / 'b'))
    assert result.returncode == 2 and f'checkpoint: no file at {tmp_path}/none.pt' in result.stdout
    assert not (tmp_path / 'b').exists()
    grid = tmp_path / 'grid.yaml'
    grid.write_text('mu: [1, 3]\nlambda: [5]\n')
    result = vdp('sweep', '--grid', str(grid), '--out', str(tmp_path / 'runs'))
    assert result.returncode == 2
    assert f"grid: unknown key 'lambda' in {grid}" in result.stderr
    (tmp_path / 'empty').mkdir()
    result = vdp('analyze', str(tmp_path / 'empty'))
    assert result.returncode == 2 and 'runs: no bag' in result.stderr


def test_a_bad_parameter_file_is_refused_before_any_process_starts(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/plant:\n  ros__parameters:\n    mu: 1.0\n   dt: [\n')
    result = vdp('run', '--params-file', str(bad), '--bag', str(tmp_path / 'b'))
    assert result.returncode == 2
    assert result.stderr.strip() == f'vdp run: error: params_file: {bad} at line 4: ' \
        "expected <block end>, but found '<block mapping start>'"
    assert result.stdout == '' and not (tmp_path / 'b').exists()  # no node ever ran


def test_a_run_longer_than_a_day_or_larger_than_the_disk_is_warned_of(tmp_path):
    """A warning, not a refusal, printed before anything starts; here the plant then
    refuses a misspelt parameter, so that the run ends at once."""
    result = vdp('run', '--t-end', '100000000', '--param', 'plant.step_timout=1.0', '--bag',
                 str(tmp_path / 'b'))
    lines = result.stderr.strip().splitlines()
    assert lines[0] == 'warning: t_end: 10000000000 steps take about 57.9 days at ~2000 steps/s'
    assert lines[1].startswith('warning: bag: about 1.6e+03 GB at 160 bytes a step, but ')
    assert result.returncode == 2 and result.stdout.startswith('refused: '), result.stdout


def test_sigterm_ends_the_whole_bench_not_only_its_stage(tmp_path):
    """SIGTERM (as `timeout` sends it) during the soak: the bench stops there, with 130,
    and starts no later stage; rclpy in the bench must not take SIGTERM over.  No run
    had hung: the soak leaves no folder."""
    proc = subprocess.Popen([str(ROOT / 'scripts' / 'bench'), '--only', 'soak,loop',
                             '--soak-fresh', '30', '--soak-persistent', '0'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, TMPDIR=str(tmp_path)))
    said = []  # its set-up's lines, then the soak's first: its handler is in by then
    while not said or not said[-1].startswith('soak: fresh processes, one at a time'):
        said.append(proc.stderr.readline())
        assert said[-1], ''.join(said)  # it ended before the soak started
    time.sleep(1.0)  # the first fresh runs under way
    assert proc.poll() is None
    proc.terminate()
    started = time.monotonic()
    out, err = proc.communicate(timeout=60)
    err = ''.join(said) + err
    assert proc.returncode == 130, out + err
    assert time.monotonic() - started < 30
    assert 'bench: interrupted' in err and '# lockstep loop benchmark' not in out
    assert list(tmp_path.glob('vdp-*')) == []


def test_a_failed_run_exits_1_with_its_cause(tmp_path):
    result = vdp('run', '--controller', 'ff', '--t-end', '20', '--param', 'plant.state_bound=3.0',
                 '--bag', str(tmp_path / 'b'))
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stdout.startswith('diverged: ') and 'diverged at t=' in result.stdout


@pytest.mark.alone  # it holds every ROS domain of the host
def test_every_ros_domain_taken_is_a_run_time_error_exit_1(tmp_path):
    from contextlib import ExitStack

    from vdp_bringup.launcher.domains import DOMAIN_IDS, domain_lease
    with ExitStack() as held:
        for domain_id in DOMAIN_IDS:
            try:
                held.enter_context(domain_lease(domain_id))
            except Exception:  # noqa: BLE001 - held by another run here: taken all the same
                pass
        result = vdp('run', '--t-end', '0.5', '--bag', str(tmp_path / 'b'))
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stderr.strip() == \
        f'vdp run: error: every ROS domain id in {DOMAIN_IDS[0]}..{DOMAIN_IDS[-1]} is in use'
    assert not (tmp_path / 'b').exists()


def test_a_sweep_logged_to_a_file_writes_plain_progress_lines(tmp_path):
    """Standard error not a terminal (CI, nohup, `> log`): lines, no carriage returns; the
    bags compressed as asked."""
    result = vdp('sweep', '--mu', '1', '--lam', '3,5', '--controllers', 'ff', '--t-end', '0.5',
                 '--compression', 'lz4', '--out', str(tmp_path / 'runs'))
    assert result.returncode == 0, result.stderr
    mcap_files = list((tmp_path / 'runs').glob('*/*.mcap'))
    assert len(mcap_files) == 2
    for mcap_file in mcap_files:
        with open(mcap_file, 'rb') as stream:
            assert {c.compression for c in make_reader(stream).get_summary().chunk_indexes} \
                == {'lz4'}
    assert '\r' not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith('sweep: ')]
    assert lines[-1].startswith('sweep: 2/2 runs, failed=0, ') and 'runs/s' in lines[-1]


def test_a_second_sweep_into_a_folder_a_sweep_is_writing_is_refused(tmp_path):
    """Two sweeps into one folder at once would run the same runs into the same bags: the
    folder is the running sweep's until it ends, and a second sweep into it is refused in
    one line, exit 2, before it runs anything."""
    import signal

    from helpers import wait_for
    from vdp_bringup.sweep import written_by_this_sweep
    from vdp_plant.errors import ParameterError
    out = tmp_path / 'runs'
    args = ['sweep', '--mu', '1', '--lam', '5', '--controllers', 'ff', '--out', str(out)]
    first = subprocess.Popen([VDP, *args, '--t-end', '1000', '--quiet'], env=plain_env(),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: list(out.glob('*/*.mcap')), 60, first)  # its run under way
        with pytest.raises(ParameterError, match='is being written by another sweep'), \
                written_by_this_sweep(out):
            pass
        second = vdp(*args, '--t-end', '1')
        assert second.returncode == 2, second.stderr
        assert second.stderr.strip().splitlines() == [
            f'vdp sweep: error: out: {out} is being written by another sweep; wait for it '
            'to end, or give another folder']
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert first.returncode == 130
    done = vdp(*args, '--t-end', '1')  # the folder is free once the sweep has ended
    assert done.returncode == 0, done.stderr
