"""What outside packages plug in through entry points, found one way for every kind: the
controllers' laws (group `vdp.controllers`, vdp_controllers.plugin) and the perturbations
(group `vdp.perturbations`, perturbations/registry.py)."""

from dataclasses import dataclass
from functools import cache
from importlib.metadata import EntryPoint, entry_points


@dataclass(frozen=True)
class Plugin:
    name: str
    target: str  # 'module:Class', the entry point's value
    package: str  # the distribution that declares it
    group: str

    def load(self) -> type:
        return EntryPoint(self.name, self.target, self.group).load()


@cache
def _installed_entry_points():
    """Every installed distribution's entry points: one scan of them all (~25 ms with the
    ROS wheels) for both groups, not one scan each."""
    return entry_points()


def find_plugins(group: str, kind: str, builtin: dict[str, str]
                 ) -> tuple[dict[str, Plugin], list[str]]:
    """({name: Plugin} of the entry points of `group`, [one-line problem]): a name taken by
    a built-in (`builtin`: {name: package}) or by two packages is a problem, named after
    `kind` ('controller', 'perturbation'), and is not a plugin."""
    by_name = {}
    for entry in _installed_entry_points().select(group=group):
        package = entry.dist.name if entry.dist else '?'
        by_name.setdefault(entry.name, {})[package] = entry.value  # one per package
    found, problems = {}, []
    for name, declared in sorted(by_name.items()):
        packages = sorted(declared)
        if name in builtin:
            problems.append(f'{kind}: the plugin {name!r} of package {packages[0]} '
                            f'clashes with the built-in {name!r} of {builtin[name]}; rename '
                            'the plugin')
        elif len(packages) > 1:
            problems.append(f'{kind}: the plugin {name!r} is declared by two packages, '
                            f'{packages[0]} and {packages[1]}; rename one')
        else:
            found[name] = Plugin(name, declared[packages[0]], packages[0], group)
    return found, problems
