"""`vdp sweep`: a grid of cases and variants into bags, in parallel, with an index."""

import argparse

from vdp_plant.arguments import argument_type, run_parameter, whole_number
from vdp_plant.validation import check

from ..axes import BACKENDS, run_axes, timing_axes
from ..cluster_connection import scheduler_address
from ..controllers import NODE_CONTROLLERS
from ..study import Case, axis_values, paper_cases
from ..sweep import PAPER_CONTROLLERS, SweepSpec, load_grid, sweep
from .run import add_compression_argument

NAME = 'sweep'
HELP = 'run a grid of cases into bags, in parallel'


def number_list(name):
    return argument_type(name, lambda text: [check(name, item) for item in text.split(',')])


def vary_axis(text):
    """'noise_std=0,0.01' -> ('noise_std', ['0', '0.01'])."""
    axis, sep, values = text.partition('=')
    if not sep or axis not in run_axes() or not values:
        raise argparse.ArgumentTypeError(
            f"must be AXIS=V1,V2 with AXIS one of {', '.join(run_axes())}, got {text!r}")
    return axis, values.split(',')


def variant(text):
    """'model_mu_ratio=0.7,delay_steps=2' -> {'model_mu_ratio': '0.7', 'delay_steps': '2'}."""
    pairs = [item.partition('=') for item in text.split(',')]
    if not all(sep and axis in run_axes() and value for axis, sep, value in pairs):
        raise argparse.ArgumentTypeError(
            f"must be AXIS=V[,AXIS=V...] with each AXIS one of {', '.join(run_axes())}, "
            f"got {text!r}")
    return {axis: value for axis, _, value in pairs}


def add_arguments(parser):
    parser.add_argument('--grid', default='paper',
                        help="'paper' (the paper's 10 cases) or a YAML grid file")
    parser.add_argument('--controllers', help='comma-separated, of '
                        f"{','.join(NODE_CONTROLLERS)}; default {','.join(PAPER_CONTROLLERS)}")
    parser.add_argument('--mu', type=number_list('mu'), help='comma-separated mu values')
    parser.add_argument('--lam', type=number_list('lam'), help='comma-separated L values')
    parser.add_argument('--t-end', type=run_parameter('t_end'))
    timing = timing_axes()
    parser.add_argument('--vary', type=vary_axis, action='append', default=[],
                        metavar='AXIS=V1,V2', help='also vary '
                        f"{', '.join(a for a in run_axes() if a not in timing)}, or for a "
                        f"timing study {', '.join(timing)} (repeatable; every combination "
                        'runs; a sweep with a timing study runs one run at a time); '
                        'noise_seed=0:100 is the seeds 0 to 99, a Monte Carlo study')
    parser.add_argument('--variant', type=variant, action='append', default=[],
                        metavar='AXIS=V[,AXIS=V]', help='one more run of each case beside the '
                        'nominal with these values together, e.g. delay_steps=2,'
                        'force_limit_ratio=1.5 (repeatable: each alone, then all together)')
    parser.add_argument('--jobs', type=whole_number('jobs'), help='parallel runs (default: cores)')
    parser.add_argument('--fresh-processes', action='store_true',
                        help='start the processes of every run anew (default: each job runs '
                        'its runs one after another on a persistent graph)')
    parser.add_argument('--scheduler', type=scheduler_address, metavar='ADDRESS',
                        help='run the runs as tasks on the Dask cluster at tcp://HOST:PORT or '
                        'tls://HOST:PORT (certificates from Dask\'s configuration; default: here)')
    parser.add_argument('--backend', choices=BACKENDS,
                        help="every run's backend: dds (default) or direct (the same bags "
                        'without DDS, for large lockstep studies; docs/sweeps-and-analysis.md)')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--out', required=True, help='folder of the bags and index.csv')
    add_compression_argument(parser)


def spec_from(args) -> SweepSpec:
    spec = SweepSpec(cases=paper_cases()) if args.grid == 'paper' else load_grid(args.grid)
    if args.mu or args.lam:
        spec.cases = [Case(mu, lam) for mu in (args.mu or [1.0]) for lam in (args.lam or [5.0])]
    if args.controllers:
        spec.controllers = args.controllers.split(',')
    if args.t_end is not None:
        spec.t_end = args.t_end
    spec.compression = args.compression
    if args.backend:
        spec.backend = args.backend
    for axis, values in args.vary:
        spec.vary[axis] = axis_values(axis, values)
    spec.variants += args.variant
    return spec


def main(args):
    rows = sweep(spec_from(args), args.out, args.jobs, progress=not args.quiet,
                 fresh_processes=args.fresh_processes, scheduler=args.scheduler)  # validates
    finished = sum(row['status'] == 'finished' for row in rows)
    # A diverged run is an answer about the loop (a study of non-ideal loops has them),
    # not a fault of the sweep: only runs that failed make the exit status 1.
    diverged = sum(row['status'] == 'diverged' for row in rows)
    print(f'sweep: {finished} of {len(rows)} runs finished'
          + (f', {diverged} diverged' if diverged else '') + f'; index {args.out}/index.csv')
    return 1 if finished + diverged < len(rows) else 0
