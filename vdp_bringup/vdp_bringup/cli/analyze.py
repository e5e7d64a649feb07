"""`vdp analyze`: the paper's tables, robust metrics and figures from a folder of bags."""

import sys
from pathlib import Path

from vdp_plant.errors import ParameterError

NAME = 'analyze'
HELP = 'tables, figures and report from bags'


def add_arguments(parser):
    parser.add_argument('runs', help='folder of bags (a sweep\'s --out)')
    parser.add_argument('--out', help='report folder (default report/<name of runs>)')


def main(args):
    from ..analysis.report import write_report
    from ..analysis.runs import find_bags
    out = args.out or str(Path('report') / Path(args.runs).name)
    if not Path(args.runs).is_dir():
        raise ParameterError(f'runs: {args.runs} is not a folder')
    if not find_bags(args.runs):
        raise ParameterError(f'runs: no bag (a folder with metadata.yaml) in {args.runs}')
    count, problems, files = write_report(args.runs, out)
    for line in problems:
        print(f'skipped {line}', file=sys.stderr)
    if not count:
        print(f'analyze: none of the bags in {args.runs} could be analysed', file=sys.stderr)
        return 1
    print(f'analyze: {count} runs, {len(problems)} skipped; report {out}/report.md')
    return 0
