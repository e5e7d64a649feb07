"""`vdp switch`: make another controller active in a running loop (this ROS domain)."""

from vdp_plant.arguments import number

NAME = 'switch'
HELP = 'make another controller active in a running loop (this ROS domain)'


def add_arguments(parser):
    parser.add_argument('to', help='ff, fb, c, pidoc, mpc, dpc, or a controller node name')
    parser.add_argument('--plant', default='/plant', help='the plant node (default /plant)')
    parser.add_argument('--timeout', type=number('timeout', positive=True), default=5.0)


def main(args):
    from ..switch import switch_controller
    node = switch_controller(args.to, args.plant, args.timeout)
    print(f'switch: {node} commands {args.plant} from the next step')
    return 0
