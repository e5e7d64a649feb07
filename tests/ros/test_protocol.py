"""The contract of docs/protocol.md, held by a controller written from that page alone: its
example node (plain rclpy, none of the project's classes), taken from the page, runs the
loop started by the user or by the launcher, and its bag equals the loop computed
directly; the same node with one piece left out fails with the line that names it."""

import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from helpers import free_domain, listening, native_executable, state_arrivals, wait_for
from vdp_bringup.analysis.records import read_run
from vdp_bringup.launcher import RunConfig, run
from vdp_bringup.launcher.domains import domain_lease
from vdp_controllers.laws import cooper2017_gains, make_control_law
from vdp_plant.bag import custom_data
from vdp_plant.closed_loop import simulate
from vdp_plant.parameters import PLANT_TIMEOUT
from vdp_plant.timebase import time_grid
from vdp_plant.topics import RUN_INFO

ROOT = Path(__file__).resolve().parents[2]
VDP = str(ROOT / 'scripts' / 'vdp')
PLANT_TIMEOUT_S = PLANT_TIMEOUT['plant_timeout'].default
# Most of this module's time is a peer's timeout waited out (the silent plant's, a
# start-up's): about a third of its wall time is CPU.
pytestmark = pytest.mark.waits


def example_node():
    """The last Python block of docs/protocol.md: the example controller."""
    blocks = re.findall(r'```python\n(.*?)```', (ROOT / 'docs' / 'protocol.md').read_text(),
                        re.S)
    return blocks[-1]


NATIVE_SOURCE = ROOT / 'vdp_native' / 'src' / 'native_controller.c'


@dataclass(frozen=True)
class Example:
    """One of the page's two examples: how it starts, and who it says it is."""
    command: Callable[[Path], str]
    controller: str
    node: str


EXAMPLES = {
    'python': Example(lambda folder: f'{sys.executable} {node_file(folder, example_node())}',
                      'mine', '/my_controller'),
    'c': Example(lambda folder: native_executable('native_controller'), 'native_c',
                 '/native_controller'),
}


def node_file(tmp_path, source, name='my_controller.py'):
    path = tmp_path / name
    path.write_text(source)
    return path


def start_node(tmp_path, source, domain):
    """The node of `source`, started by hand in ROS domain `domain`, as a user would."""
    return subprocess.Popen([sys.executable, str(node_file(tmp_path, source))],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain),
                                     ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def direct_c(t_end):
    law = make_control_law('c', 5.0, 1.0, cooper2017_gains())
    return simulate(law, time_grid(0.01, t_end), 1.0, 1.0, 0.0)


def assert_is_the_direct_loop(bag, t_end, controller='mine'):
    record, want = read_run(bag), direct_c(t_end)
    for name in ('x', 'v', 'force'):
        assert np.array_equal(getattr(record, name), np.array(getattr(want, name))), name
    info = record.run_info['controller']
    assert info['controller'] == controller
    assert info['parameters'] == {'mu': 1.0, 'lam': 5.0}
    assert all(isinstance(value, float) for value in info['parameters'].values())
    return record


def test_the_example_started_by_the_user_gives_the_direct_loop(tmp_path):
    """Started once the loop's first state is older than the peers' plant_timeout (6 s),
    which counts from the plant's first state, resent all along the handshake."""
    domain = free_domain()  # `vdp run` in a process of its own takes it
    bag = tmp_path / 'mine'
    with state_arrivals(domain) as arrivals:
        loop = subprocess.Popen([VDP, 'run', '--controller', 'external', '--domain-id',
                                 str(domain), '--t-end', '5', '--bag', str(bag)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: arrivals, 60, loop)
        first_state = min(arrival.at for arrival in arrivals.values())
        wait_for(lambda: time.monotonic() > first_state + PLANT_TIMEOUT_S + 0.5, 60, loop)
    node = start_node(tmp_path, example_node(), domain)
    out, err = loop.communicate(timeout=120)
    node_out = node.communicate(timeout=30)[0]
    assert loop.returncode == 0, out + err + node_out
    assert node.returncode == 0, node_out
    assert out.startswith('finished: 501 steps')
    record = assert_is_the_direct_loop(bag, 5.0)
    assert record.counts['/vdp/desired'] == 501
    stats = custom_data(bag)['vdp.stats.controller']  # its run stats reached the bag
    assert stats['steps'] == 501 and stats['node'] == '/my_controller'


@pytest.mark.parametrize('example', EXAMPLES.values(), ids=EXAMPLES)
def test_the_example_started_by_the_launcher_is_reported_like_a_built_in(tmp_path, example):
    done = subprocess.run([VDP, 'run', '--controller', 'external', '--controller-cmd',
                           example.command(tmp_path), '--t-end', '5', '--bag',
                           str(tmp_path / 'mine')], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    record = assert_is_the_direct_loop(tmp_path / 'mine', 5.0, example.controller)
    assert record.run_info['controller']['node'] == example.node
    stats = custom_data(tmp_path / 'mine')['vdp.stats.controller']
    assert stats['steps'] == 501 and stats['clock_ns'] == 5_000_000_000  # simulated time
    shown = subprocess.run([VDP, 'show', str(tmp_path / 'mine')], capture_output=True,
                           text=True, timeout=120)
    assert shown.returncode == 0, shown.stdout + shown.stderr
    assert shown.stdout.startswith(f'mine: {example.controller.upper()} mu=1 L=5, finished'), \
        shown.stdout


def test_the_pages_c_example_is_the_native_controller_colcon_builds():
    """docs/protocol.md shows vdp_native's source whole, so the page's C example is the one
    the tests above run."""
    blocks = re.findall(r'```c\n(.*?)```', (ROOT / 'docs' / 'protocol.md').read_text(), re.S)
    assert blocks == [NATIVE_SOURCE.read_text()]


# One piece of the contract left out at a time, and what the run then says.  The plant
# gives its peers STARTUP_TIMEOUT_S: more than one of Fast DDS's 3 s announcement periods,
# since a node that missed the plant's first announcements is found at the next one (with
# 3 s, a clean clone once saw nothing at all of the node, and this message says so).
STARTUP_TIMEOUT_S = 8.0
OMISSIONS = [
    ('no run info', lambda s: s.replace("        self.info_pub.publish(",
                                        "        (lambda message: None)("),
     'no peers after 8 s: missing controller (no run info with role controller) and '
     'recorder (no run info)'),
    ('no desired', lambda s: s.replace("        self.desired_pub.publish(desired)\n", ""),
     'no peers after 8 s: missing controller (no /vdp/desired for t=0) and recorder '
     '(no run info)'),
    ('wrong stamp', lambda s: s.replace("            command.header.stamp = msg.header.stamp\n",
                                        "            command.header.stamp.sec = 99\n"),
     'no peers after 8 s: missing controller (no command for t=0)'),
]


@pytest.mark.parametrize('what, change, says', OMISSIONS, ids=[o[0] for o in OMISSIONS])
def test_a_node_that_leaves_out_a_piece_is_told_which(tmp_path, what, change, says):
    """The node is up before the loop starts, so that in the plant's STARTUP_TIMEOUT_S it
    has sent all it ever sends: what the plant then names missing is what the node leaves
    out."""
    source = change(example_node())
    assert source != example_node(), 'the example no longer has the piece this test removes'
    with domain_lease() as domain:
        node = start_node(tmp_path, source, domain)
        try:
            with listening(domain, RUN_INFO, lambda *_: None) as probe:
                wait_for(lambda: 'my_controller' in probe.get_node_names(), 60, node)
            result = run(RunConfig(bag=str(tmp_path / 'b'), controller='external', t_end=1.0,
                                   domain_id=domain,
                                   params={'plant': {'startup_timeout': STARTUP_TIMEOUT_S}}))
        finally:
            node.kill()
            node.communicate(timeout=30)
    assert result.status == 'failed'
    assert says in result.reason, result.reason


def test_a_run_info_without_the_controllers_name_is_refused_by_the_readers(tmp_path):
    source = example_node().replace("'controller': 'mine', ", '')
    assert source != example_node()
    result = run(RunConfig(bag=str(tmp_path / 'b'), controller='external', t_end=1.0,
                           controller_cmd=f'{sys.executable} {node_file(tmp_path, source)}'))
    assert result.ok, result.summary()  # the loop itself does not need it
    shown = subprocess.run([VDP, 'show', str(tmp_path / 'b')], capture_output=True, text=True,
                           timeout=120)
    assert shown.returncode == 2
    assert shown.stderr.strip() == (
        f"vdp show: error: bag: {tmp_path / 'b'}: the controller's run info lacks "
        "'controller' (docs/protocol.md says what a run info holds)")


def test_the_external_controller_is_refused_where_it_cannot_run(tmp_path):
    for args, says in (
            (['--controller', 'external', '--composed'], 'composed: the external controller '
             'runs in a process of its own; drop --composed'),
            (['--controller-cmd', 'my_node'], 'controller_cmd: starts an external controller; '
             'give --controller external with it'),
            (['--controller', 'external', '--switch-at', '1:c'], 'switch_at: switching to or '
             'from the external controller is not supported; declare your node as a '
             'controller of its own (docs/plugins.md) to switch to it')):
        done = subprocess.run([VDP, 'run', *args, '--bag', str(tmp_path / 'b')],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and done.stderr.strip().endswith(says), done.stderr
    done = subprocess.run([VDP, 'sweep', '--mu', '1', '--controllers', 'ff,external', '--out',
                           str(tmp_path / 'runs')], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "controllers: must be one of" in done.stderr
    assert not (tmp_path / 'b').exists() and not (tmp_path / 'runs').exists()


def check_controller(command):
    return subprocess.run([VDP, 'check-controller', 'external', '--controller-cmd', command],
                          capture_output=True, text=True, timeout=300)


def kept_folder(done) -> Path | None:
    """The folder of logs and bags a failing check kept, as its last line names it."""
    kept = re.search(r"the controller's logs and the runs' bags in (\S+)", done.stdout)
    return Path(kept[1]) if kept else None


def remove_kept_folder(done):
    """A test that wants the check to fail removes what it kept once it has passed (a
    failing test keeps it to be dug from)."""
    folder = kept_folder(done)
    assert folder and folder.is_dir(), done.stdout
    shutil.rmtree(folder)


def with_logs(done) -> str:
    """The check's output and the end of each log it kept: what a failure is dug from."""
    kept = kept_folder(done)
    logs = sorted(kept.glob('*.log')) if kept else []
    tails = [f'--- {log.name}\n' + '\n'.join(log.read_text().splitlines()[-30:])
             for log in logs]
    return '\n'.join([done.stdout + done.stderr, *tails])


@pytest.mark.parametrize('example', EXAMPLES.values(), ids=EXAMPLES)
def test_the_contract_check_passes_the_example(tmp_path, example):
    done = check_controller(example.command(tmp_path))
    assert done.returncode == 0, with_logs(done)
    lines = done.stdout.splitlines()
    assert [line.split(':')[0] + ':' + line.split(':')[1] for line in lines[:-1]] == [
        'pass: run info', 'pass: state 0', 'pass: desired trajectory', 'pass: resent state',
        'pass: frame_id', 'pass: end of the run', 'pass: silent plant', 'pass: short run',
        'skip: direct loop', 'skip: switch']
    assert lines[-1] == 'check-controller: external: every check passed (2 skipped)'


@pytest.mark.parametrize('what, change, says', [
    OMISSIONS[2][:2] + ("FAIL: state 0: answered state 0 with commands stamped [99000000000] "
                        "ns (the stamp must be the state's, copied)",),
    OMISSIONS[0][:2] + ('FAIL: run info: no run info with role controller on /vdp/run_info '
                        'within 10 s of its node joining the graph',)],
    ids=['wrong stamp', 'no run info'])
def test_the_contract_check_fails_with_the_line_that_names_it(tmp_path, what, change, says):
    done = check_controller(f'{sys.executable} {node_file(tmp_path, change(example_node()))}')
    assert done.returncode == 1, done.stdout + done.stderr
    assert says in done.stdout.splitlines(), done.stdout
    assert 'checks failed' in done.stdout.splitlines()[-1]
    remove_kept_folder(done)


# For a node to import the tests' helpers: to say which Fast DDS segments of its own it
# holds (the ports' files, fastrtps_port<N>, are its domain's).
HELPERS_ON_PATH = f"import os\nimport sys\nsys.path.insert(0, {str(ROOT / 'tests')!r})\n"


def test_a_node_that_outlives_a_silent_plant_fails_that_check_alone(tmp_path):
    """The silent plant's session runs beside the loop's runs: a node that never ends
    when the plant falls silent fails that check, in its place, with the last line of its
    session's log, and passes the others."""
    silent = example_node().replace(
        'self.end(1)  # the plant fell silent',
        "from helpers import shared_memory_segments; "
        "print('segments', *shared_memory_segments(os.getpid()), flush=True); "
        "print('the plant fell silent', flush=True)")
    assert silent != example_node(), 'the example no longer ends when the plant falls silent'
    source = HELPERS_ON_PATH + silent
    done = check_controller(f'{sys.executable} {node_file(tmp_path, source)}')
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[6] == ('FAIL: silent plant: still running 13 s after the plant fell silent; '
                        'its log ends: the plant fell silent'), with_logs(done)
    assert [line.split(':')[0] for line in lines[:-1]] == \
        ['pass'] * 6 + ['FAIL', 'pass', 'skip', 'skip']
    assert lines[-1].startswith('check-controller: 1 of 10 checks failed')
    assert sorted(p.name for p in kept_folder(done).glob('*.log')) == \
        ['controller.log', 'silent-plant.log']
    # The node was killed at its session's end: its shared memory went with it.
    said = (kept_folder(done) / 'silent-plant.log').read_text().splitlines()
    segments = [line.split()[1:] for line in said if line.startswith('segments ')][-1]
    left = [path for segment in segments for path in (segment, f'{segment}_el')
            if Path(path).exists()]
    assert segments and left == [], segments
    remove_kept_folder(done)


def test_a_silent_session_whose_node_never_answers_says_so(tmp_path, monkeypatch):
    """The node's plant_timeout counts from its first state: where the silent plant's
    session gets no answer to state 0 (a start slowed beside the loop's runs), the check
    says that, not that the node outlived a plant that never began."""
    from vdp_bringup import conformance
    monkeypatch.setattr(conformance, 'SILENT_START_S', 2.0)
    never = [sys.executable, '-c', "print('starting', flush=True); import time; time.sleep(60)"]
    check = conformance.silent_plant_check(never, tmp_path / 'silent-plant.log')
    assert (check.ok, check.detail) == (False, 'no command for state 0 within 2 s of its '
                                        'start, so its plant never began; its log ends: '
                                        'starting')


def test_the_run_info_wait_counts_from_the_node_joining_the_graph(tmp_path, monkeypatch):
    """A process slow to start (PIDOC's imports beside the loop's runs took more than the
    10 s once) is not a node without run info: the wait counts from its node's joining."""
    from vdp_bringup import conformance
    monkeypatch.setattr(conformance, 'START_S', 1.0)
    slow = 'import time\ntime.sleep(3)  # a slow start\n' + example_node()
    argv = [sys.executable, str(node_file(tmp_path, slow))]
    checks = conformance.probe_checks(argv, tmp_path / 'controller.log')
    log = (tmp_path / 'controller.log').read_text()
    assert [check.line() for check in checks][0] == "pass: run info: /my_controller, " \
        "controller 'mine'", log
    assert all(check.ok for check in checks), [check.line() for check in checks]


@pytest.mark.parametrize('code, says', [
    ('import time; time.sleep(60)', 'its node did not join the graph within 2 s of its start'),
    ('import sys; sys.exit(3)', 'it exited with code 3 before its node joined the graph')],
    ids=['hangs', 'exits'])
def test_a_process_whose_node_never_joins_fails_the_run_info_check_saying_so(
        tmp_path, monkeypatch, code, says):
    from vdp_bringup import conformance
    monkeypatch.setattr(conformance, 'JOIN_S', 2.0)
    monkeypatch.setattr(conformance, 'ANSWER_S', 0.5)
    checks = conformance.probe_checks([sys.executable, '-c', code],
                                      tmp_path / 'controller.log')
    assert [check.line() for check in checks] == [
        f'FAIL: run info: no run info: {says}', 'FAIL: state 0: no command for state 0 within '
        '0.5 s']


def test_the_contract_check_skips_what_a_built_in_cannot_do():
    """PIDOC cannot be switched to, and its law is a network: both checks are skipped,
    with the reason, and the rest pass."""
    done = subprocess.run([VDP, 'check-controller', 'pidoc'], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, with_logs(done)
    lines = done.stdout.splitlines()
    assert 'skip: switch: switch_at: switching to or from pidoc is not supported yet' in lines
    assert 'skip: direct loop: the law of pidoc is not known here' in lines
    assert lines[-1] == 'check-controller: pidoc: every check passed (2 skipped)'
