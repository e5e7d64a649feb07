"""A node of the user's own, declared once as a controller (vdp_controllers.plugin.
ExternalNode through the entry point group vdp.controllers): the example node of
docs/protocol.md, in a package built in an overlay, swept over cases beside C (here and on
a Dask cluster), reported, switched to and back, and put through vdp check-controller,
wherever a controller name goes."""

import csv
import re

import numpy as np
import pytest

from helpers import ROOT, assert_switches_to_and_back, build_overlay, local_cluster, shell
from vdp_bringup.analysis.records import read_run

SETUP = '''from setuptools import setup

setup(name='mine_node', version='0.1.0', packages=['mine_node'],
      data_files=[('share/ament_index/resource_index/packages', ['resource/mine_node']),
                  ('share/mine_node', ['package.xml'])],
      entry_points={'vdp.controllers': ['mine = mine_node.declare:MINE']})
'''
PACKAGE = '''<?xml version="1.0"?>
<package format="3">
  <name>mine_node</name><version>0.1.0</version><description>mine</description>
  <maintainer email="you@example.com">you</maintainer><license>Apache-2.0</license>
  <export><build_type>ament_python</build_type></export>
</package>
'''
DECLARE = '''from vdp_controllers.plugin import ExternalNode

MINE = ExternalNode('python3 -m mine_node.node', node='my_controller')
'''


@pytest.fixture(scope='module')
def overlay(tmp_path_factory):
    workspace = tmp_path_factory.mktemp('declared')
    package = workspace / 'src' / 'mine_node'
    (package / 'mine_node').mkdir(parents=True)
    (package / 'resource').mkdir()
    (package / 'resource' / 'mine_node').write_text('')
    (package / 'setup.py').write_text(SETUP)
    (package / 'package.xml').write_text(PACKAGE)
    (package / 'mine_node' / '__init__.py').write_text('')
    (package / 'mine_node' / 'declare.py').write_text(DECLARE)
    blocks = re.findall(r'```python\n(.*?)```', (ROOT / 'docs' / 'protocol.md').read_text(), re.S)
    (package / 'mine_node' / 'node.py').write_text(blocks[-1])  # the page's example node
    build_overlay(workspace)
    return workspace


def test_it_is_swept_beside_c_and_reported(overlay, tmp_path):
    runs, report = tmp_path / 'runs', tmp_path / 'report'
    done = shell(f'vdp sweep --mu 1,2 --lam 5 --controllers c,mine --t-end 3 --out {runs} '
                 f'--quiet && vdp analyze {runs} --out {report}', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    with open(runs / 'index.csv', newline='') as stream:
        rows = {row['name']: row for row in csv.DictReader(stream)}
    assert {name: row['status'] for name, row in rows.items()} == dict.fromkeys(
        ['c_mu1_lam5', 'mine_mu1_lam5', 'c_mu2_lam5', 'mine_mu2_lam5'], 'finished')
    # The example is C with the paper's gains: the same loop, bit for bit.
    for mu in (1, 2):
        mine, c = read_run(runs / f'mine_mu{mu}_lam5'), read_run(runs / f'c_mu{mu}_lam5')
        assert np.array_equal(mine.force, c.force) and np.array_equal(mine.x, c.x)
        assert mine.run_info['controller']['node'] == '/my_controller'
    with open(report / 'robust_metrics.csv', newline='') as stream:
        assert {m['controller'] for m in csv.DictReader(stream)} == {'C', 'MINE'}


def test_a_run_switches_to_it_and_back(overlay, tmp_path):
    assert_switches_to_and_back(overlay, tmp_path / 'switched', 'mine', 'my_controller')


def test_check_controller_takes_its_name(overlay):
    done = shell('vdp check-controller mine', [overlay], timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'pass: switch: C to it at 0.5 s and back at 1 s' in done.stdout
    assert 'pass: direct loop' not in done.stdout  # its law is not known here: skipped


def test_a_cluster_whose_workers_have_the_overlay_runs_it(overlay, tmp_path):
    with local_cluster(tmp_path, [overlay]) as address:
        done = shell(f'vdp sweep --mu 1 --lam 5 --controllers mine --t-end 2 --scheduler '
                     f'{address} --out {tmp_path / "runs"} --quiet', [overlay])
    assert done.returncode == 0, done.stdout + done.stderr
    assert read_run(tmp_path / 'runs' / 'mine_mu1_lam5').counts['/vdp/state'] == 201


def test_it_cannot_be_composed(overlay, tmp_path):
    done = shell(f'vdp run --controller mine --composed --bag {tmp_path / "b"}', [overlay])
    assert done.returncode == 2
    assert done.stderr.strip().endswith('composed: the mine controller runs in a process of '
                                        'its own; drop --composed'), done.stderr
