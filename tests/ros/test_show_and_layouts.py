"""A quick look at one run (`vdp show`), and the Foxglove and PlotJuggler layouts: every
topic and field they name is in a recorded bag."""

import json
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from helpers import interrupted_vdp_run
from vdp_bringup.analysis.metrics import rms_error
from vdp_bringup.launcher import RunConfig, run
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.bag import read_messages
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid

ROOT = Path(__file__).resolve().parents[2]
VDP = str(ROOT / 'scripts' / 'vdp')
LAYOUTS = Path(get_package_share_directory('vdp_bringup')) / 'layouts'


@pytest.fixture(scope='module')
def c_bag(tmp_path_factory):
    bag = tmp_path_factory.mktemp('show') / 'c_run'
    assert run(RunConfig(bag=str(bag), controller='c', t_end=30.0)).ok
    return bag


def test_show_draws_the_run_and_prints_its_metrics(c_bag, tmp_path):
    out = tmp_path / 'look.png'
    result = subprocess.run([VDP, 'show', str(c_bag), '--out', str(out)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    law = make_control_law('c', 5.0, 1.0, resolve_gains('cooper2017', 1.0))
    want = simulate(law, time_grid(0.01, 30.0), 1.0)
    t = np.array(want.t)
    rms = rms_error(t, np.array(want.x), 5.0 * np.sin(t), 5.0)
    # the velocity error and the chattering from their definitions, over t >= 10 s
    window = t >= 10.0
    vel = np.sqrt(np.mean((np.array(want.v) - 5.0 * np.cos(t))[window] ** 2)) / 5.0
    change = np.mean(np.abs(np.diff(np.array(want.applied)[window[:-1]])))
    assert result.stdout.startswith(
        f"c_run: C mu=1 L=5, finished: RMS error / L (last 20 s) {rms:.4f}, converged; "
        f"x' RMS error / L {vel:.4f}, force change {change:.3g} N a step; 3001 steps, "
        'loop '), result.stdout
    assert result.stdout.strip().endswith(f'figure {out}')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 20_000


def test_show_works_on_an_interrupted_run(tmp_path):
    bag = tmp_path / 'cut'
    proc, _, _ = interrupted_vdp_run(VDP, bag, ['--controller', 'ff', '--t-end', '300'])
    assert proc.returncode == 130
    result = subprocess.run([VDP, 'show', str(bag)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert re.match(r'cut: FF mu=1 L=5, interrupted: RMS error / L \(last 20 s\) \d\.\d{4}, '
                    r"(not )?converged; x' RMS error / L \d\.\d{4}, force change \S+ N a "
                    r'step; \d+ steps', result.stdout), result.stdout
    assert Path(str(bag) + '.png').exists()


def resolve(message, fields):
    """The value at a field path ['points[0]', 'positions[0]'] of a deserialized message;
    a JointState joint is named by its joint name, as PlotJuggler does."""
    for field in fields:
        name, _, index = field.partition('[')
        if hasattr(message, 'name') and name in list(message.name) and not index:
            joint = list(message.name).index(name)
            message = type('Joint', (), {k: getattr(message, k)[joint]
                                         for k in ('position', 'velocity')})
            continue
        message = getattr(message, name)
        if index:
            message = message[int(index.rstrip(']'))]
    return float(message)


def first_messages(bag):
    topics, _ = read_messages(bag)
    return {topic: entry.messages[0] for topic, entry in topics.items()}


def foxglove_paths(layout):
    for config in layout['configById'].values():
        for entry in config.get('paths', []) + [config.get('xAxisPath') or {}]:
            if entry.get('value'):
                yield entry['value']


def test_the_foxglove_layout_names_topics_and_fields_of_a_bag(c_bag):
    layout = json.loads((LAYOUTS / 'vdp.foxglove.json').read_text())
    messages = first_messages(c_bag)
    paths = list(foxglove_paths(layout))
    assert len(paths) == 8
    for path in paths:
        topic, *fields = path.split('.')
        assert topic in messages, path
        resolve(messages[topic], fields)
    panels = layout['configById']
    assert panels['RawMessages!status']['topicPath'] in messages


def test_the_plotjuggler_layout_names_topics_and_fields_of_a_bag(c_bag):
    root = ET.parse(LAYOUTS / 'vdp.plotjuggler.xml').getroot()
    messages = first_messages(c_bag)
    names = [value for curve in root.iter('curve')
             for key, value in curve.attrib.items() if key in ('name', 'curve_x', 'curve_y')
             if ';' not in value]
    assert len(names) == 9
    for name in names:
        topic = next(t for t in messages if name.startswith(t + '/'))
        resolve(messages[topic], name[len(topic) + 1:].split('/'))
    assert {t.get('name') for t in root.iter('topic')} <= set(messages)
