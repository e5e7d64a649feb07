"""The run's parameters as a ROS parameter file, the one every node of the run reads."""

from pathlib import Path

import yaml

from vdp_plant.errors import ParameterError
from vdp_plant.topics import PLANT_NODE, RECORDER_NODE

from ..controllers import CONTROLLERS, NODE_CONTROLLERS


def write_params_file(folder, config):
    """The run's parameters as a ROS parameter file, one section per node."""
    params = config.node_parameters()
    document = {f'/{PLANT_NODE}': {'ros__parameters': params['plant']},
                f'/{RECORDER_NODE}': {'ros__parameters': params['recorder']}}
    for controller in config.controllers():
        spec = CONTROLLERS[controller]
        values = dict(params['controller'])
        if not spec.uses_gains:
            values.pop('gains', None)
        elif 'gains' not in values:
            values['gains'] = config.gains
        if spec.needs_dt:
            values.setdefault('dt', float(config.dt))
        if spec.knows_actuator:
            values.setdefault('delay_steps', int(config.delay_steps))
            values.setdefault('force_limit', float(config.force_limit))
        document[f'/{spec.node_name}'] = {'ros__parameters': values}
    path = Path(folder, 'params.yaml')
    path.write_text(yaml.safe_dump(document, sort_keys=True))
    return str(path)


# Every node's parameters and their ROS types, for checking a user's parameter file before
# anything starts (a node refuses unknown names and wrong types too, but only once it
# runs).  tests/ros/test_ros_ecosystem.py holds this to what the nodes declare.
_CONTROLLER = {'lam': 'double', 'mu': 'double', 'plant_timeout': 'double',
               'step_delay': 'double'}
_GAINS = {'gains': 'string', 'kp': 'double', 'kd': 'double', 'q': 'double[]', 'r': 'double'}
_MPC = {'dt': 'double', 'horizon': 'integer', 'hold_steps': 'integer', 'weight_x': 'double',
        'weight_v': 'double',
        'weight_force': 'double', 'force_bound': 'double', 'solver': 'string'}
_OWN = {'pidoc': {'checkpoint': 'string', 'mode': 'string'},
        'mpc': _MPC,
        'ampc': {**_MPC, 'delay_steps': 'integer', 'force_limit': 'double',
                 'estimator_window': 'integer', 'estimator_forgetting': 'double',
                 'estimator_prior_weight': 'double'},
        'dpc': {'checkpoint': 'string', 'dt': 'double', 'policy': 'string'}}
NODE_PARAMETERS = {
    PLANT_NODE: {
        **dict.fromkeys(('mu', 'x0', 'v0', 'dt', 't_end', 'rtol', 'atol', 'step_timeout',
                         'startup_timeout', 'resend_period', 'recorder_timeout', 'state_bound',
                         'noise_std', 'disturbance_amplitude', 'disturbance_start',
                         'disturbance_frequency', 'force_limit'), 'double'),
        **dict.fromkeys(('integrator', 'active_controller', 'switch_at', 'disturbance',
                         'clock'), 'string'),
        'real_time_factor': 'double',
        'noise_seed': 'integer', 'delay_steps': 'integer', 'wait_for_recorder': 'bool'},
    RECORDER_NODE: {'bag': 'string', 'topics': 'string[]', 'require_info': 'string[]',
                    'require_stats': 'string[]', 'close_timeout': 'double',
                    'plant_timeout': 'double', 'compression': 'string',
                    'require_controllers': 'integer', 'launch': 'string'},
    **{spec.node_name: {**_CONTROLLER, **(_GAINS if spec.uses_gains else {}),
                        **_OWN.get(spec.name, {}), **dict(getattr(spec, 'parameters', ())),
                        **({'dt': 'double'} if spec.needs_dt else {})}
       for spec in NODE_CONTROLLERS.values()},
}
COMMON_PARAMETERS = {'use_sim_time': 'bool'}  # rclpy's own, on every node
WILDCARDS = ('/**', '**', '/*')
_TYPES = {'double': float, 'integer': int, 'bool': bool, 'string': str}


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
        if node not in WILDCARDS and name not in NODE_PARAMETERS:
            raise ParameterError(f"params_file: {path} line {line}: unknown node {node!r}; "
                                 f"the nodes are {', '.join(sorted(NODE_PARAMETERS))}")
        params = document[node].get('ros__parameters') \
            if isinstance(document[node], dict) else None
        if not isinstance(params, dict):
            raise ParameterError(f'params_file: {path} line {line}: {node} must hold '
                                 'ros__parameters, a mapping')
        lines = key_lines(key_lines(section).get('ros__parameters', (line, None))[1])
        # A wildcard reaches every node, and each refuses what it does not have.
        known = {**COMMON_PARAMETERS, **NODE_PARAMETERS.get(name, {})}
        for parameter, value in params.items():
            at = lines.get(parameter, (line,))[0]
            if parameter not in known:
                raise ParameterError(f'params_file: {path} line {at}: {parameter!r} is not a '
                                     f'parameter of {node}')
            why = type_error(known[parameter], value)
            if why:
                raise ParameterError(f'params_file: {path} line {at}: {node} {parameter}: {why}')
