"""`vdp new-controller NAME --out DIR`: the package of a controller plugin, ready to build."""

NAME = 'new-controller'
HELP = 'write a minimal ament_python package of a controller plugin (law, entry point, test)'


def add_arguments(parser):
    parser.add_argument('name', help="the controller's name (--controller NAME), e.g. pd")
    parser.add_argument('--out', required=True,
                        help='the src folder of your workspace; the package is OUT/NAME_controller')


def main(args):
    from ..scaffold import new_controller, next_steps
    root = new_controller(args.name, args.out)
    run = f'vdp run --controller {args.name} --bag runs/{args.name}'
    print(f'new-controller: {root}; ' + next_steps(args.out, run))
    return 0
