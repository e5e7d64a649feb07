"""`vdp show`: a quick look at one run, a figure and one line of metrics."""

from pathlib import Path

NAME = 'show'
HELP = "draw one run's time history and phase portrait, print its metrics"


def add_arguments(parser):
    parser.add_argument('bag', help='the rosbag2 directory of the run')
    parser.add_argument('--out', metavar='FILE.png',
                        help='the figure (default: BAG.png beside the bag)')


def main(args):
    from ..analysis.show import load, show_figure, summary_line
    record = load(args.bag)
    line = summary_line(args.bag, record)
    out = args.out or str(Path(args.bag).resolve()) + '.png'
    show_figure(out, record, line)
    print(f'{line}; figure {out}')
    return 0
