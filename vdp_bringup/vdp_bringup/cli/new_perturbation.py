"""`vdp new-perturbation NAME --out DIR`: the package of a perturbation plugin, ready to build."""

NAME = 'new-perturbation'
HELP = 'write a minimal ament_python package of a perturbation plugin (class, entry point, test)'


def add_arguments(parser):
    parser.add_argument('name', help="the perturbation's name (and its setting's: --NAME), "
                        'e.g. bias')
    parser.add_argument('--out', required=True, help='the src folder of your workspace; the '
                        'package is OUT/NAME_perturbation')


def main(args):
    from ..scaffold import new_perturbation, next_steps
    root = new_perturbation(args.name, args.out)
    run = f'vdp run --controller c --{args.name} 0.1 --bag runs/{args.name}'
    print(f'new-perturbation: {root}; ' + next_steps(args.out, run))
    return 0
