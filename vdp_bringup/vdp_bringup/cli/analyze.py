"""`vdp analyze`: the paper's tables, robust metrics and figures from a folder of bags."""

import os
import sys
from pathlib import Path

from vdp_plant.arguments import whole_number
from vdp_plant.errors import ParameterError

from ..cluster_connection import scheduler_address

NAME = 'analyze'
HELP = 'tables, figures and report from bags'


def add_arguments(parser):
    parser.add_argument('runs', nargs='+', help="folders of bags (a sweep's --out); several "
                        'make one report')
    parser.add_argument('--out', help='report folder (default report/<name of the first runs>)')
    parser.add_argument('--jobs', type=whole_number('jobs'),
                        help='processes reading bags (default: cores)')
    parser.add_argument('--scheduler', type=scheduler_address, metavar='ADDRESS',
                        help='read the bags as tasks on the Dask cluster at tcp://HOST:PORT or '
                        'tls://HOST:PORT (certificates from Dask\'s configuration) instead')


def main(args):
    from ..analysis.report import write_report
    from ..analysis.runs import find_bags
    out = args.out or str(Path('report') / Path(args.runs[0]).name)
    for folder in args.runs:
        if not Path(folder).is_dir():
            raise ParameterError(f'runs: {folder} is not a folder')
        if not find_bags(folder):
            raise ParameterError(f'runs: no bag (a folder with metadata.yaml) in {folder}')
    count, problems, files = write_report(args.runs, out, args.jobs or os.cpu_count() or 1,
                                          args.scheduler)
    for line in problems:
        print(f'skipped {line}', file=sys.stderr)
    if not count:
        print(f"analyze: none of the bags in {', '.join(args.runs)} could be analysed",
              file=sys.stderr)
        return 1
    print(f'analyze: {count} runs, {len(problems)} skipped; report {out}/report.md')
    return 0
