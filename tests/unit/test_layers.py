"""The packages point one way, read from the sources: each imports only packages below it,
and each package.xml declares the vdp packages it imports."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Bottom to top: a package may import those before it, never one after it.
LAYERS = ['vdp_plant', 'vdp_controllers', 'vdp_pidoc', 'vdp_dpc', 'vdp_bringup']
BELOW = {name: set(LAYERS[:i]) for i, name in enumerate(LAYERS)}
# The two learned controllers are peers on one layer: what they share (the checkpoint
# format) lives below both, so neither imports the other.
BELOW['vdp_dpc'] -= {'vdp_pidoc'}


def imported_packages(package):
    """{vdp package: first file importing it} of every import in `package`'s sources,
    lazy imports inside functions included."""
    found = {}
    for path in sorted((ROOT / package / package).rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top in LAYERS and top != package:
                    found.setdefault(top, path.relative_to(ROOT))
    return found


@pytest.mark.parametrize('package', LAYERS)
def test_a_package_imports_only_packages_below_it(package):
    upward = {name: path for name, path in imported_packages(package).items()
              if name not in BELOW[package]}
    assert not upward, f'{package} imports packages above it: {upward}'


@pytest.mark.parametrize('package', LAYERS)
def test_package_xml_declares_the_vdp_packages_it_imports(package):
    manifest = ET.parse(ROOT / package / 'package.xml').getroot()
    declared = {e.text for e in manifest if e.tag in ('depend', 'exec_depend')}
    assert set(imported_packages(package)) <= declared


def test_the_launch_file_belongs_to_the_top_package():
    assert (ROOT / 'vdp_bringup' / 'launch' / 'vdp.launch.py').exists()
    assert not (ROOT / 'vdp_plant' / 'launch').exists()


def test_the_check_would_catch_an_upward_import(tmp_path, monkeypatch):
    """The check itself can fail: a lazy upward import in a function is found."""
    fake = tmp_path / 'vdp_plant' / 'vdp_plant'
    fake.mkdir(parents=True)
    (fake / 'x.py').write_text('def f():\n    from vdp_bringup.study import Case\n')
    monkeypatch.setattr(__import__(__name__), 'ROOT', tmp_path)
    assert 'vdp_bringup' in imported_packages('vdp_plant')
