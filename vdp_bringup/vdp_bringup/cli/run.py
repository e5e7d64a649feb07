"""`vdp run`: one closed loop, recorded to a bag."""

import argparse
import sys

import yaml

from vdp_plant.arguments import argument_type, number, run_parameter
from vdp_plant.bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from vdp_plant.dynamics import INTEGRATORS

from ..axes import run_axes
from ..controllers import CONTROLLERS
from ..launcher import ROLES, RunConfig, run

NAME = 'run'
HELP = 'run one closed loop and record it to a bag'
EXIT_CODES = {'finished': 0, 'refused': 2, 'interrupted': 130}  # any other status: 1


def node_param(text):
    """'plant.step_timeout=2.0' -> ('plant', 'step_timeout', 2.0); the value is YAML."""
    key, sep, value = text.partition('=')
    role, dot, name = key.partition('.')
    if not sep or not dot or not name or role not in ROLES:
        raise argparse.ArgumentTypeError(
            f"must be NODE.NAME=VALUE with NODE one of {', '.join(ROLES)}, got {text!r}")
    try:
        return role, name, yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f'value of {key} is not valid YAML: {value!r}') from None


def switch(text):
    """'20:fb' -> (20.0, 'fb')."""
    when, sep, controller = text.partition(':')
    if not sep or controller not in CONTROLLERS:
        raise argparse.ArgumentTypeError(
            f"must be T:CONTROLLER with CONTROLLER one of {', '.join(CONTROLLERS)}, got {text!r}")
    return number('switch_at', nonnegative=True)(when), controller


def add_case_arguments(parser):
    """The case and the plant: what a run and a study share."""
    parser.add_argument('--controller', choices=sorted(CONTROLLERS), default='ff',
                        help=f'{controller_help()}; default ff')
    parser.add_argument('--mu', type=run_parameter('mu'), default=1.0,
                        help='van der Pol nonlinearity (default 1)')
    parser.add_argument('--lam', type=run_parameter('lam'), default=5.0,
                        help='desired amplitude L of x_d = L sin t (default 5)')
    parser.add_argument('--t-end', type=run_parameter('t_end'), default=50.0,
                        help='end of the run in s (default 50)')
    parser.add_argument('--x0', type=run_parameter('x0'), nargs=2, default=(1.0, 0.0),
                        metavar=('X', 'V'), help='initial state (default 1 0)')
    parser.add_argument('--integrator', choices=INTEGRATORS, default='rk4',
                        help='plant integrator (default rk4, as Simulink ode4)')


def controller_help() -> str:
    """Each controller with what it is: 'ff (feed-forward), fb (linearized feedback), ...'."""
    return ', '.join(f'{name} ({spec.description})' if spec.description else name
                     for name, spec in CONTROLLERS.items())


def add_axis_arguments(parser):
    """An option for every loop variable that is one (axes.py): the perturbations, the
    loop's step, the controllers' model and gains, the clock and the timing study's."""
    group = parser.add_argument_group('loop variables (each also a sweep axis)')
    for axis in run_axes().values():
        if not axis.option:
            continue
        if isinstance(axis.axis.default, bool):
            group.add_argument(axis.option_name, action='store_true', dest=axis.name,
                               help=axis.axis.help)
            continue
        # A choice is argparse's to check (its 'invalid choice' line); the rest, the axis's.
        kind = None if axis.choices else argument_type(axis.name, axis.parse)
        group.add_argument(axis.option_name, dest=axis.name, default=axis.axis.default,
                           type=kind, choices=axis.choices, metavar=axis.axis.metavar,
                           help=axis.axis.help)


def add_graph_arguments(parser):
    """Switching, node parameters, the ROS domain and the bag."""
    parser.add_argument('--switch-at', type=switch, action='append', default=[],
                        metavar='T:CONTROLLER', help='switch the active controller at time T, '
                        'e.g. 20:fb (repeatable; the controllers run side by side)')
    parser.add_argument('--standby', default='', metavar='C1,C2',
                        help='more controllers side by side, to switch to with vdp switch')
    parser.add_argument('--param', type=node_param, action='append', default=[],
                        metavar='NODE.NAME=VALUE',
                        help='any node parameter, e.g. plant.step_timeout=2.0 (repeatable)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file for every node, applied after the options '
                        '(e.g. share/vdp_bringup/config/paper_mu3_lam5.yaml; repeatable)')
    parser.add_argument('--domain-id', type=int, help='ROS domain of the run (default: a free '
                        'one); name it to reach the run from outside, e.g. with vdp switch')
    parser.add_argument('--controller-cmd', default='', metavar='COMMAND',
                        help='with --controller external: the command that starts your own '
                        'controller node, e.g. "ros2 run my_pkg my_node" (default: you start '
                        'it yourself in the run\'s --domain-id; docs/protocol.md)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag at --bag')
    parser.add_argument('--bag', required=True, help='rosbag2 directory to create')
    add_compression_argument(parser)


def add_compression_argument(parser):
    parser.add_argument('--compression', choices=tuple(COMPRESSIONS), default=DEFAULT_COMPRESSION,
                        help="compression of the bag's MCAP chunks (default zstd; every MCAP "
                        'reader decompresses them)')


def add_arguments(parser):
    add_case_arguments(parser)
    add_axis_arguments(parser)
    add_graph_arguments(parser)


def config_from(args) -> RunConfig:
    params = {}
    for role, name, value in args.param:
        params.setdefault(role, {})[name] = value
    config = RunConfig(bag=args.bag, controller=args.controller, mu=args.mu, lam=args.lam,
                       t_end=args.t_end, x0=tuple(args.x0), integrator=args.integrator,
                       params=params, switch_at=tuple(args.switch_at), domain_id=args.domain_id,
                       standby=tuple(filter(None, args.standby.split(','))),
                       overwrite=args.overwrite, params_files=tuple(args.params_file),
                       compression=args.compression, controller_cmd=args.controller_cmd)
    for axis in run_axes().values():
        if axis.option and getattr(args, axis.name) is not None:
            config.set_axis(axis.name, getattr(args, axis.name))
    return config


def main(args):
    config = config_from(args)
    for line in config.warnings(config.validated()):  # bad input is refused here first
        print(line, file=sys.stderr)
    result = run(config)
    print(result.summary())
    return EXIT_CODES.get(result.status, 1)
