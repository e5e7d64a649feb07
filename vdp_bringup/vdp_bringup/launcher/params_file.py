"""The run's parameters as a ROS parameter file, the one every node of the run reads."""

from functools import cache
from pathlib import Path

import yaml

from vdp_plant.bag_storage import YAML_DUMPER
from vdp_plant.errors import ParameterError
from vdp_plant.parameters import PLANT_TIMEOUT, parameter_types
from vdp_plant.perturbations import perturbation_settings
from vdp_plant.topics import PLANT_NODE, RECORDER_NODE

from ..controllers import CONTROLLERS, NODE_CONTROLLERS

# What a controller that plans for the loop is told of it (ControllerSpec.told), unless
# its parameters say otherwise: {its parameter: the run's value}.
LOOP_VALUES = {
    'delay_steps': lambda config: int(config.delay_steps),
    'force_limit': lambda config: float(config.force_limit),
    'measurement_noise': lambda config: float(config.noise_std),  # its Kalman filter's
}


def node_sections(config) -> dict[str, dict]:
    """{node name: parameters} of every node of the run, each value in its declared type:
    what `vdp run` writes into the run's parameter file and the launch file hands each node."""
    params = config.node_parameters()
    types = node_parameter_types()
    sections = {PLANT_NODE: params['plant'], RECORDER_NODE: params['recorder']}
    for controller in config.controllers():
        spec = CONTROLLERS[controller]
        if not spec.composable:
            continue  # a node of the user's own: it gets its parameters as -p (executables.py)
        values = dict(params['controller'])
        if not spec.uses_gains:
            values.pop('gains', None)
        elif 'gains' not in values:
            values['gains'] = config.gains
        if spec.needs_dt:
            values.setdefault('dt', float(config.dt))
        for name in spec.told:
            values.setdefault(name, LOOP_VALUES[name](config))
        sections[spec.node_name] = values
    return {node: typed_section(types.get(node, {}), values) for node, values in sections.items()}


def write_params_files(folder, config) -> list[str]:
    """The run's parameters as a ROS parameter file, one section per node, and after it a
    copy of each of the user's parameter files with its values read with the declared
    types (40 for a double is 40.0): the files every node of the run reads, in order."""
    document = {f'/{node}': {'ros__parameters': values}
                for node, values in node_sections(config).items()}
    path = Path(folder, 'params.yaml')
    path.write_text(yaml_text(document))
    types = node_parameter_types()
    return [str(path)] + [write_typed_copy(Path(folder, f'user_params_{i}.yaml'), user, types)
                          for i, user in enumerate(config.params_files)]


def yaml_text(document) -> str:
    """`document` as yaml.safe_dump writes it, by libyaml's emitter (PyYAML's own is pure
    Python: ~1 ms a run's parameter file against ~0.25 ms, at every run of a sweep)."""
    return yaml.dump(document, Dumper=YAML_DUMPER, sort_keys=True)


def typed_section(types: dict, values: dict) -> dict:
    return {name: typed(types[name], value) if name in types else value
            for name, value in values.items()}


def write_typed_copy(path: Path, user_file: str, types: dict) -> str:
    """A copy of the user's parameter file, each value of a known parameter in its type."""
    document, _ = load_params_file(user_file)
    for node, section in document.items():
        if node in WILDCARDS:  # every node's: typed by whichever declares the name
            known = {k: v for table in types.values() for k, v in table.items()}
        else:
            known = types.get(node.lstrip('/'), {})
        section['ros__parameters'] = typed_section(known, section['ros__parameters'])
    path.write_text(yaml_text(document))
    return str(path)


# Every node's parameters and their ROS types, for checking a user's parameter file before
# anything starts (a node refuses unknown names and wrong types too, but only once it
# runs).  tests/ros/test_ros_ecosystem.py holds this to what the nodes declare.  The
# controllers' come from the tables their nodes declare from (ControllerSpec.parameter_table);
# the plant's own are below, those of its perturbations from their declarations.
_PLANT = {
    **dict.fromkeys(('mu', 'x0', 'v0', 'dt', 't_end', 'rtol', 'atol', 'step_timeout',
                     'startup_timeout', 'resend_period', 'recorder_timeout', 'state_bound',
                     'real_time_factor'), 'double'),
    **dict.fromkeys(('integrator', 'active_controller', 'switch_at', 'standby', 'clock'),
                    'string'),
    'wait_for_recorder': 'bool'}
_RECORDER = {'bag': 'string', 'topics': 'string[]', 'require_info': 'string[]',
             'require_stats': 'string[]', 'close_timeout': 'double',
             'compression': 'string', 'require_controllers': 'integer', 'launch': 'string',
             **parameter_types(PLANT_TIMEOUT)}


@cache
def node_parameter_types() -> dict[str, dict[str, str]]:
    """{node: {parameter: ROS type}} of every node a run can have, plugins' included
    (found now, if they were not yet)."""
    return {
        PLANT_NODE: {**_PLANT, **{s.name: s.ros_type for s in perturbation_settings()}},
        RECORDER_NODE: _RECORDER,
        **{spec.node_name: parameter_types(spec.parameter_table())
           for spec in NODE_CONTROLLERS.values() if spec.composable},
    }


COMMON_PARAMETERS = {'use_sim_time': 'bool'}  # rclpy's own, on every node
WILDCARDS = ('/**', '**', '/*')
_TYPES = {'double': float, 'integer': int, 'bool': bool, 'string': str}


def typed(ros_type: str, value):
    """`value` as a parameter of `ros_type`: 40 is 40.0 for a double, as a user means it."""
    if ros_type == 'double' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if ros_type == 'double[]' and isinstance(value, list):
        return [typed('double', item) for item in value]
    if ros_type == 'integer' and isinstance(value, float) and value == int(value):
        return int(value)
    return value


def type_error(kind, value):
    """Why `value` is no ROS parameter of type `kind`, or None.  ROS is strict: 1 is an
    integer and no double, so a double must be written 1.0."""
    if kind.endswith('[]'):
        if not isinstance(value, list):
            return f'must be a list of {kind[:-2]}, got {value!r}'
        bad = [item for item in value if type_error(kind[:-2], item)]
        return f'must be a list of {kind[:-2]}, got {value!r}' if bad else None
    ok = type(value) is _TYPES[kind]  # bool is an int to Python, not to ROS
    return None if ok else f'must be a {kind}, got {value!r} ({type(value).__name__})'


def load_params_file(path):
    """The YAML document of a parameter file; ParameterError naming the line if it is none."""
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ParameterError(f'params_file: cannot read {path}: {error.strerror}') from None
    try:
        return yaml.safe_load(text), yaml.compose(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or 'not valid YAML'
        raise ParameterError(f'params_file: {path}{where}: {problem}') from None


def key_lines(node):
    """{key: line} of a YAML mapping node, for naming the line of a bad entry."""
    if not isinstance(node, yaml.MappingNode):
        return {}
    return {key.value: (key.start_mark.line + 1, value) for key, value in node.value}


def check_params_file(path):
    """Refuse a parameter file that is not valid YAML, names a node that is no node of a
    run, or a parameter a node does not have, or gives a value of the wrong type: one line
    naming the file and the line, before any process starts."""
    document, tree = load_params_file(path)
    if not isinstance(document, dict):
        raise ParameterError(f'params_file: {path}: must map node names to ros__parameters')
    for node, (line, section) in key_lines(tree).items():
        name = node.lstrip('/')
        types = node_parameter_types()
        if node not in WILDCARDS and name not in types:
            raise ParameterError(f"params_file: {path} line {line}: unknown node {node!r}; "
                                 f"the nodes are {', '.join(sorted(types))}")
        params = document[node].get('ros__parameters') \
            if isinstance(document[node], dict) else None
        if not isinstance(params, dict):
            raise ParameterError(f'params_file: {path} line {line}: {node} must hold '
                                 'ros__parameters, a mapping')
        lines = key_lines(key_lines(section).get('ros__parameters', (line, None))[1])
        # A wildcard reaches every node, and each refuses what it does not have.
        known = {**COMMON_PARAMETERS, **types.get(name, {})}
        for parameter, value in params.items():
            at = lines.get(parameter, (line,))[0]
            if parameter not in known:
                raise ParameterError(f'params_file: {path} line {at}: {parameter!r} is not a '
                                     f'parameter of {node}')
            why = type_error(known[parameter], typed(known[parameter], value))
            if why:
                raise ParameterError(f'params_file: {path} line {at}: {node} {parameter}: {why}')
