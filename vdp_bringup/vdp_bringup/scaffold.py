"""`vdp new-controller NAME --out DIR` and `vdp new-perturbation NAME --out DIR`: a minimal
ament_python package of a controller plugin (vdp_controllers/plugin.py) or of a
perturbation plugin (vdp_plant/perturbations/) that builds with colcon on top of the
project's workspace and runs unchanged: its class, its entry point, package.xml, and a
test (`vdp check-controller` on the controller; the perturbation's bag over DDS against
the loop computed directly with it, bit for bit)."""

import keyword
import re
from pathlib import Path

from vdp_plant.errors import ParameterError

NAME = re.compile(r'^[a-z][a-z0-9_]{0,30}$')

LAW = '''"""{label}: feed-forward of the desired trajectory plus PD feedback on its error.

Change `force` (and `parameters`) to your law; `vdp run --controller {name}` runs it.
"""

from vdp_controllers.laws import desired_trajectory
from vdp_controllers.plugin import ControlLaw, Parameter


class {cls}(ControlLaw):
    parameters = {{
        'kp': Parameter(25.0, 'gain on the position error x - x_d'),
        'kd': Parameter(10.0, 'gain on the velocity error dx/dt - dx_d/dt'),
    }}

    def __init__(self, mu, lam, kp, kd):
        if kp < 0 or kd < 0:
            raise ValueError(f'kp, kd: must be >= 0, got {{kp}}, {{kd}}')
        self.mu, self.lam, self.kp, self.kd = mu, lam, kp, kd
        self.steps = 0

    def force(self, t, x, v):
        """The force for the state (x, v) at t: mu is the controller's model of the
        plant's, lam the amplitude L of x_d = L sin t."""
        self.steps += 1
        xd, vd, ad = desired_trajectory(t, self.lam)
        feedforward = ad - self.mu * (1.0 - xd * xd) * vd + xd  # the inverse dynamics of x_d
        return feedforward - self.kp * (x - xd) - self.kd * (v - vd)

    def stats(self):
        return {{'law_steps': self.steps}}
'''

TEST = '''"""{name} put through the loop's contract (vdp check-controller): the handshake, a
resent state, the end of a run, a plant that falls silent, a short run whose bag equals
the loop computed directly with this law, and a switch to it and back."""

import subprocess


def test_{name}_passes_the_loops_contract():
    done = subprocess.run(['vdp', 'check-controller', '{name}'], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'pass: direct loop' in done.stdout
'''

PACKAGE_XML = '''<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>{package}</name>
  <version>0.1.0</version>
  <description>The {name} {kind} of the van der Pol loop, a vdp-control plugin.</description>
  <maintainer email="you@example.com">you</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>{depends}</exec_depend>
  <test_depend>vdp_bringup</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
'''

SETUP_PY = '''from setuptools import find_packages, setup

package_name = '{package}'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    description='The {name} {kind} of the van der Pol loop, a vdp-control plugin.',
    license='Apache-2.0',
    # {entry_comment}
    entry_points={{'{group}': ['{name} = {package}.{module}:{cls}']}},
)
'''

SETUP_CFG = '''[develop]
script_dir=$base/lib/{package}
[install]
install_scripts=$base/lib/{package}
'''


PERTURBATION = '''"""{label}: a constant offset on the measured x, as a miscalibrated sensor
gives.  A sensor stage: the controller sees it, the plant's state does not (the true state
is recorded beside it).

Change `measure` (or make it an actuator or load stage with `act`) and `settings`;
`vdp run --{name} 0.1`, `vdp sweep --vary {name}=0,0.1` and `ros2 launch ... {name}:=0.1`
take it.
"""

from vdp_plant.perturbations import Perturbation, Setting
from vdp_plant.validation import finite_number


def _offset(value):
    return finite_number('{name}', value)


class {cls}(Perturbation):
    name = '{name}'
    stage = 'sensor'  # or 'actuator' (between the command and the plant) or 'load'
    # A title: a panel in the report's robustness.png; robustness: a robustness map.
    settings = (Setting('{name}', 0.0, 'offset added to the measured x (0: none)', _offset,
                        title='{name}: offset on the measured x', robustness=True),)

    def __init__(self, {name}=0.0):
        self.offset = _offset({name})

    @property
    def active(self):
        return bool(self.offset)  # 0 changes nothing: the run is the ideal one

    def measure(self, t, x, v):
        return x + self.offset, v
'''

PERTURBATION_TEST = '''"""{name} over DDS: a run with it equals the loop computed directly
with the same perturbation, bit for bit, and records the true state beside what the
controller saw."""

import subprocess

import numpy as np

from vdp_bringup.analysis.records import read_run
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.perturbations import Perturbations
from vdp_plant.timebase import time_grid


def test_{name}_over_dds_equals_the_loop_computed_directly(tmp_path):
    bag = tmp_path / 'bag'
    done = subprocess.run(['vdp', 'run', '--controller', 'c', '--t-end', '3', '--{name}', '0.1',
                           '--bag', str(bag)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    record = read_run(bag)
    law = make_control_law('c', 5.0, 1.0, resolve_gains('cooper2017', 1.0))
    want = simulate(law, time_grid(0.01, 3.0), 1.0,
                    perturbations=Perturbations.from_settings({{'{name}': 0.1}}))
    for name in ('x', 'v', 'force'):
        assert np.array_equal(getattr(record, name), np.array(getattr(want, name))), name
    assert record.counts['/vdp/true_state'] == 301
'''


def _names(name: str, taken: dict[str, str], kind: str) -> None:
    if not NAME.match(name) or keyword.iskeyword(name):
        raise ParameterError(f'name: must be a lower-case Python name of 1-31 letters, digits '
                             f'and _, starting with a letter, got {name!r}')
    if name in taken:
        raise ParameterError(f"name: {name!r} is taken by the {kind} of package "
                             f"{taken[name]}; choose another")


def write_package(root: Path, files: dict[str, str], values: dict[str, str]) -> Path:
    """Write each of `files` ({path in the package: template}) under `root`, filled in."""
    if root.exists():
        raise ParameterError(f'out: {root} exists already; choose another folder')
    for relative, template in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.format(**values))
    return root


def _package_files(package: str, module: str, source: str, test: str, name: str):
    return {'package.xml': PACKAGE_XML, 'setup.py': SETUP_PY, 'setup.cfg': SETUP_CFG,
            f'resource/{package}': '', f'{package}/__init__.py': '',
            f'{package}/{module}.py': source, f'test/test_{name}.py': test}


def new_controller(name: str, out: str | Path) -> Path:
    """Write the package of the controller `name` as out/NAME_controller; its path."""
    from .controllers import CONTROLLERS
    _names(name, {n: spec.package for n, spec in CONTROLLERS.items()}, 'controller')
    package = f'{name}_controller'
    values = {'name': name, 'package': package, 'label': name.upper(), 'kind': 'controller',
              'depends': 'vdp_controllers', 'group': 'vdp.controllers', 'module': 'law',
              'entry_comment': f"The controller's name and its law: vdp run --controller {name}.",
              'cls': ''.join(part.capitalize() for part in name.split('_')) + 'Law'}
    return write_package(Path(out) / package,
                         _package_files(package, 'law', LAW, TEST, name), values)


def new_perturbation(name: str, out: str | Path) -> Path:
    """Write the package of the perturbation `name` as out/NAME_perturbation; its path."""
    from vdp_plant.perturbations import perturbation_classes

    from .axes import run_axes
    taken = {cls.name: 'vdp_plant' for cls in perturbation_classes()}
    taken.update({axis: 'vdp_bringup (a loop variable)' for axis in run_axes()})
    _names(name, taken, 'perturbation')
    package = f'{name}_perturbation'
    values = {'name': name, 'package': package, 'label': name, 'kind': 'perturbation',
              'depends': 'vdp_plant', 'group': 'vdp.perturbations', 'module': 'perturbation',
              'entry_comment': f'The perturbation and its class: vdp run --{name} VALUE.',
              'cls': ''.join(part.capitalize() for part in name.split('_'))}
    return write_package(Path(out) / package, _package_files(
        package, 'perturbation', PERTURBATION, PERTURBATION_TEST, name), values)


def next_steps(out: str | Path, run: str) -> str:
    """What to do with a written package: build it on top of the project, then `run`."""
    return (f'build it on top of the project: source ros_ws/install/setup.bash; colcon build '
            f'--base-paths {out}; source install/setup.bash; {run}')
