"""`vdp replay`: republish a recorded run on its topics with /clock."""

from vdp_plant.arguments import number

NAME = 'replay'
HELP = 'republish a recorded run with /clock'


def add_arguments(parser):
    parser.add_argument('bag', help='the rosbag2 directory to play')
    parser.add_argument('--rate', type=number('rate', nonnegative=True), default=1.0,
                        help='times real time (default 1; 0 = as fast as possible)')
    parser.add_argument('--topics', help='comma-separated topics (default all)')
    parser.add_argument('--wait-for', type=int, default=0, metavar='N',
                        help='wait until every topic has N subscribers before playing')


def main(args):
    from ..replay import replay
    topics = args.topics.split(',') if args.topics else None
    count = replay(args.bag, args.rate, topics, args.wait_for)
    print(f'replay: {count} messages from {args.bag}')
    return 0
