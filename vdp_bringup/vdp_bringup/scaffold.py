"""`vdp new-controller NAME --out DIR`: a minimal ament_python package of a controller
plugin (vdp_controllers/plugin.py) that builds with colcon on top of the project's
workspace and runs unchanged: its law, its entry point, package.xml, and a test that
runs `vdp check-controller` on it."""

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
  <description>The {name} controller of the van der Pol loop, a vdp-control plugin.</description>
  <maintainer email="you@example.com">you</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>vdp_controllers</exec_depend>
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
    description='The {name} controller of the van der Pol loop, a vdp-control plugin.',
    license='Apache-2.0',
    # The controller's name and its law: vdp run --controller {name}.
    entry_points={{'vdp.controllers': ['{name} = {package}.law:{cls}']}},
)
'''

SETUP_CFG = '''[develop]
script_dir=$base/lib/{package}
[install]
install_scripts=$base/lib/{package}
'''


def new_controller(name: str, out: str | Path) -> Path:
    """Write the package of the controller `name` as out/NAME_controller; its path."""
    if not NAME.match(name) or keyword.iskeyword(name):
        raise ParameterError(f'name: must be a lower-case Python name of 1-31 letters, digits '
                             f'and _, starting with a letter, got {name!r}')
    from .controllers import CONTROLLERS
    if name in CONTROLLERS:
        raise ParameterError(f"name: {name!r} is taken by the controller of package "
                             f"{CONTROLLERS[name].package}; choose another")
    package = f'{name}_controller'
    root = Path(out) / package
    if root.exists():
        raise ParameterError(f'out: {root} exists already; choose another folder')
    values = {'name': name, 'package': package, 'label': name.upper(),
              'cls': ''.join(part.capitalize() for part in name.split('_')) + 'Law'}
    files = {'package.xml': PACKAGE_XML, 'setup.py': SETUP_PY, 'setup.cfg': SETUP_CFG,
             f'resource/{package}': '', f'{package}/__init__.py': '',
             f'{package}/law.py': LAW, f'test/test_{name}.py': TEST}
    for relative, template in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.format(**values))
    return root
