"""`vdp new-perturbation NAME --out DIR`: the package of a perturbation plugin, ready to build."""

NAME = 'new-perturbation'
HELP = 'write a minimal ament_python package of a perturbation plugin (class, entry point, test)'


def add_arguments(parser):
    parser.add_argument('name', help="the perturbation's name (and its setting's: --NAME), "
                        'e.g. bias')
    parser.add_argument('--out', required=True, help='the src folder of your workspace; the '
                        'package is OUT/NAME_perturbation')


def main(args):
    from ..scaffold import new_perturbation
    root = new_perturbation(args.name, args.out)
    print(f'new-perturbation: {root}; build it on top of the project: source '
          f'ros_ws/install/setup.bash; colcon build --base-paths {args.out}; source '
          f'install/setup.bash; vdp run --controller c --{args.name} 0.1 --bag runs/{args.name}')
    return 0
