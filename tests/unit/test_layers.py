"""The packages point one way, read from the sources: each imports only packages below it,
each package.xml declares the vdp packages it imports, and inside a package no two
modules import each other, directly or round a longer cycle."""

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Bottom to top: a package may import those before it, never one after it.
LAYERS = ['vdp_plant', 'vdp_controllers', 'vdp_pidoc', 'vdp_dpc', 'vdp_gym', 'vdp_rl',
          'vdp_bringup']
BELOW = {name: set(LAYERS[:i]) for i, name in enumerate(LAYERS)}
# The two learned controllers are peers on one layer: what they share (the checkpoint
# format) lives below both, so neither imports the other.
BELOW['vdp_dpc'] -= {'vdp_pidoc'}
# The environment is their peer too: a learned controller's loop without ROS.
BELOW['vdp_gym'] -= {'vdp_pidoc', 'vdp_dpc'}
# The model-free policy is trained in the environment, beside the other two.
BELOW['vdp_rl'] -= {'vdp_pidoc', 'vdp_dpc'}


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


def module_imports(package):
    """{module: {modules of `package` it imports}}, relative and lazy imports included;
    `from .x import y` counts as importing x and, where y is a module, x.y."""
    base = ROOT / package
    modules = {}
    for path in sorted((base / package).rglob('*.py')):
        parts = list(path.relative_to(base).with_suffix('').parts)
        is_package = parts[-1] == '__init__'
        modules['.'.join(parts[:-1] if is_package else parts)] = (path, is_package)
    edges = {}
    for name, (path, is_package) in modules.items():
        here = name.split('.') if is_package else name.split('.')[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                parent = node.module or ''
                if node.level:  # relative: from the module's own package, up level - 1
                    anchor = here[:len(here) - node.level + 1]
                    parent = '.'.join(anchor + ([node.module] if node.module else []))
                targets.add(parent)
                targets.update(f'{parent}.{alias.name}' for alias in node.names)
        edges[name] = {t for t in targets if t in modules and t != name}
    return edges


def import_cycle(edges):
    """One cycle of modules importing each other, as a list, or None."""
    done, path = set(), []

    def visit(module):
        path.append(module)
        for target in sorted(edges[module]):
            if target in path:
                return path[path.index(target):] + [target]
            if target not in done:
                cycle = visit(target)
                if cycle:
                    return cycle
        path.pop()
        done.add(module)
        return None
    for module in sorted(edges):
        if module not in done:
            cycle = visit(module)
            if cycle:
                return cycle
    return None


@pytest.mark.parametrize('package', LAYERS)
def test_no_two_modules_of_a_package_import_each_other(package):
    cycle = import_cycle(module_imports(package))
    assert cycle is None, f"{package}: {' -> '.join(cycle)}"


def test_the_cycle_check_finds_a_lazy_mutual_import(tmp_path, monkeypatch):
    """What the analysis and the cluster once did: each imported the other in a function."""
    fake = tmp_path / 'vdp_bringup' / 'vdp_bringup'
    (fake / 'analysis').mkdir(parents=True)
    (fake / '__init__.py').write_text('')
    (fake / 'analysis' / '__init__.py').write_text('')
    (fake / 'analysis' / 'runs.py').write_text('def f():\n    from ..cluster import g\n')
    (fake / 'cluster.py').write_text('def g():\n    from .analysis.runs import f\n')
    monkeypatch.setattr(__import__(__name__), 'ROOT', tmp_path)
    assert import_cycle(module_imports('vdp_bringup')) == [
        'vdp_bringup.analysis.runs', 'vdp_bringup.cluster', 'vdp_bringup.analysis.runs']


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
