"""`vdp new-controller NAME --out DIR`: the package of a controller plugin, ready to build."""

NAME = 'new-controller'
HELP = 'write a minimal ament_python package of a controller plugin (law, entry point, test)'


def add_arguments(parser):
    parser.add_argument('name', help="the controller's name (--controller NAME), e.g. pd")
    parser.add_argument('--out', required=True,
                        help='the src folder of your workspace; the package is OUT/NAME_controller')


def main(args):
    from ..scaffold import new_controller
    root = new_controller(args.name, args.out)
    print(f'new-controller: {root}; build it on top of the project: source '
          f'ros_ws/install/setup.bash; colcon build --base-paths {args.out}; source '
          f'install/setup.bash; vdp run --controller {args.name} --bag runs/{args.name}')
    return 0
