"""vdp: the project's command line.

  vdp run --controller ff --mu 1 --lam 5 --bag runs/ff
"""

import argparse
import signal
import sys
from pathlib import Path

import yaml

from .dynamics import INTEGRATORS
from .launcher import ROLES, RunConfig, run
from .registry import CONTROLLERS
from .validation import ParameterError, finite_number


def argument_type(name, parse):
    """An argparse type from `parse`, which raises ParameterError('name: why') on bad text:
    argparse then prints 'argument --name: why'."""
    def checked(text):
        try:
            return parse(text)
        except ParameterError as error:
            raise argparse.ArgumentTypeError(str(error).split(': ', 1)[1]) from None
    checked.__name__ = name  # argparse names the type in its messages
    return checked


def number(name, **constraints):
    return argument_type(name, lambda text: finite_number(name, text, **constraints))


def whole_number(name, minimum=1, multiple_of=1):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum or value % multiple_of:
            multiple = f' and a multiple of {multiple_of}' if multiple_of > 1 else ''
            raise argparse.ArgumentTypeError(
                f'must be a whole number >= {minimum}{multiple}, got {text!r}')
        return value
    parse.__name__ = name
    return parse


def node_param(text):
    """'plant.step_timeout=2.0' -> ('plant', 'step_timeout', 2.0); the value is YAML."""
    key, sep, value = text.partition('=')
    role, dot, name = key.partition('.')
    if not sep or not dot or not name or role not in ROLES:
        raise argparse.ArgumentTypeError(
            f"must be NODE.NAME=VALUE with NODE one of {', '.join(ROLES)}, got {text!r}")
    try:
        return role, name, yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f'value of {key} is not valid YAML: {value!r}') from None


def switch(text):
    """'20:fb' -> (20.0, 'fb')."""
    when, sep, controller = text.partition(':')
    if not sep or controller not in CONTROLLERS:
        raise argparse.ArgumentTypeError(
            f"must be T:CONTROLLER with CONTROLLER one of {', '.join(CONTROLLERS)}, got {text!r}")
    return number('switch_at', nonnegative=True)(when), controller


def disturbance(text):
    from .perturbations import parse_disturbance
    return argument_type('disturbance', parse_disturbance)(text)


def add_run_arguments(parser):
    parser.add_argument('--controller', choices=sorted(CONTROLLERS), default='ff',
                        help='ff (feed-forward), fb (feedback), c (combined), pidoc; default ff')
    parser.add_argument('--mu', type=number('mu', nonnegative=True), default=1.0,
                        help='van der Pol nonlinearity (default 1)')
    parser.add_argument('--lam', type=number('lam', positive=True), default=5.0,
                        help='desired amplitude L of x_d = L sin t (default 5)')
    parser.add_argument('--t-end', type=number('t_end', positive=True), default=50.0,
                        help='end of the run in s (default 50)')
    parser.add_argument('--dt', type=number('dt', positive=True), default=0.01,
                        help='loop step in s (default 0.01)')
    parser.add_argument('--x0', type=number('x0'), nargs=2, default=(1.0, 0.0),
                        metavar=('X', 'V'), help='initial state (default 1 0)')
    parser.add_argument('--integrator', choices=INTEGRATORS, default='rk4',
                        help='plant integrator (default rk4, as Simulink ode4)')
    from vdp_controllers.laws import GAIN_SETS  # the controllers own their gain sets
    parser.add_argument('--gains', choices=GAIN_SETS,
                        default='cooper2017', help='FB/C gains (default cooper2017)')
    parser.add_argument('--model-mu', type=number('model_mu', nonnegative=True),
                        help="the controller's model of mu (default: the plant's --mu)")
    parser.add_argument('--noise-std', type=number('noise_std', nonnegative=True), default=0.0,
                        help="Gaussian sensor noise on x and x' (default 0)")
    parser.add_argument('--noise-seed', type=int, default=0, help='seed of the noise')
    parser.add_argument('--disturbance', type=disturbance, default=('none', 0.0, 0.0, 1.0),
                        metavar='KIND:AMPLITUDE[:START[:FREQUENCY]]',
                        help='force disturbance: step, impulse or sine, e.g. step:0.5:20')
    parser.add_argument('--switch-at', type=switch, action='append', default=[],
                        metavar='T:CONTROLLER', help='switch the active controller at time T, '
                        'e.g. 20:fb (repeatable; the controllers run side by side)')
    parser.add_argument('--standby', default='', metavar='C1,C2',
                        help='more controllers side by side, to switch to with vdp switch')
    parser.add_argument('--param', type=node_param, action='append', default=[],
                        metavar='NODE.NAME=VALUE',
                        help='any node parameter, e.g. plant.step_timeout=2.0 (repeatable)')
    parser.add_argument('--params-file', action='append', default=[], metavar='FILE',
                        help='ROS parameter file for every node, applied after the options '
                        '(e.g. share/vdp_plant/config/paper_mu3_lam5.yaml; repeatable)')
    parser.add_argument('--domain-id', type=int, help='ROS domain of the run (default: a free '
                        'one); name it to reach the run from outside, e.g. with vdp switch')
    parser.add_argument('--composed', action='store_true',
                        help='all nodes in one process on one executor')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag at --bag')
    parser.add_argument('--bag', required=True, help='rosbag2 directory to create')


def config_from(args):
    params = {}
    for role, name, value in args.param:
        params.setdefault(role, {})[name] = value
    return RunConfig(bag=args.bag, controller=args.controller, mu=args.mu, lam=args.lam,
                     t_end=args.t_end, dt=args.dt, x0=tuple(args.x0),
                     integrator=args.integrator, gains=args.gains, params=params,
                     model_mu=args.model_mu, noise_std=args.noise_std,
                     noise_seed=args.noise_seed, disturbance=args.disturbance,
                     switch_at=tuple(args.switch_at), domain_id=args.domain_id,
                     standby=tuple(filter(None, args.standby.split(','))),
                     composed=args.composed, overwrite=args.overwrite,
                     params_files=tuple(args.params_file))


def command_run(args):
    result = run(config_from(args))
    print(result.summary())
    return {'finished': 0, 'refused': 2, 'interrupted': 130}.get(result.status, 1)


def command_train_pidoc(args):
    import torch
    from tqdm import tqdm

    from vdp_pidoc.checkpoint import checkpoint_name, save
    from vdp_pidoc.training import TrainConfig, train
    if args.threads:
        torch.set_num_threads(args.threads)
    config = TrainConfig(mu=args.mu, lam=args.lam, t_end=args.t_end, dt=args.dt,
                         max_iter=args.max_iter, seed=args.seed, reduction=args.reduction,
                         ic_target=args.ic_target, adam_steps=args.adam_steps,
                         plateau_window=args.plateau_window, plateau_rtol=args.plateau_rtol,
                         max_time_s=args.max_time, compile=args.compile,
                         precision=args.precision)
    out = args.out or f'runs/pidoc/{checkpoint_name(args.mu, args.lam)}'
    init = None
    if args.init:
        from vdp_pidoc.checkpoint import CheckpointError, load
        init = load(args.init, architecture=[1] + [config.width] * config.depth + [1])
        case = init[1]['case']
        if (case['mu'], case['lam'], case['t_end'], case['dt']) != \
                (config.mu, config.lam, config.t_end, config.dt):
            raise CheckpointError(f'checkpoint: {args.init} was trained for another case: {case}')
    bar = tqdm(total=args.max_iter, unit='it', desc=f'PIDOC mu={args.mu:g} L={args.lam:g}',
               disable=args.quiet)

    def progress(iteration, terms, elapsed):
        bar.update(iteration - bar.n)
        bar.set_postfix({k: f'{v:.3e}' for k, v in terms.items()}, refresh=False)
    result = train(config, progress, init)
    bar.close()
    save(out, result.net, result.metadata)
    meta = result.metadata
    terms = ', '.join(f'{k} {v:.4e}' for k, v in meta['final_loss'].items())
    print(f"{meta['stop']}: {meta['iterations']} iterations in {meta['wall_s']:.1f} s "
          f"({terms}); saved {out}")
    return 0


def number_list(name):
    return argument_type(name, lambda text: [finite_number(name, item)
                                             for item in text.split(',')])


def vary_axis(text):
    """'noise_std=0,0.01' -> ('noise_std', ['0', '0.01'])."""
    from .sweep import VARY_FIELDS
    axis, sep, values = text.partition('=')
    if not sep or axis not in VARY_FIELDS or not values:
        raise argparse.ArgumentTypeError(
            f"must be AXIS=V1,V2 with AXIS one of {', '.join(VARY_FIELDS)}, got {text!r}")
    return axis, values.split(',')


def command_sweep(args):
    from .sweep import Case, SweepSpec, load_grid, paper_cases
    if args.grid == 'paper':
        spec = SweepSpec(cases=paper_cases())
    else:
        spec = load_grid(args.grid)
    if args.mu or args.lam:
        spec.cases = [Case(mu, lam) for mu in (args.mu or [1.0]) for lam in (args.lam or [5.0])]
    if args.controllers:
        spec.controllers = args.controllers.split(',')
    if args.t_end is not None:
        spec.t_end = args.t_end
    for axis, values in args.vary:
        spec.vary[axis] = values
    from .sweep import sweep
    rows = sweep(spec, args.out, args.jobs, progress=not args.quiet)  # it validates spec
    failed = [row for row in rows if row['status'] != 'finished']
    print(f'sweep: {len(rows) - len(failed)} of {len(rows)} runs finished; index '
          f'{args.out}/index.csv')
    return 1 if failed else 0


def command_analyze(args):
    from .report import write_report
    out = args.out or str(Path('report') / Path(args.runs).name)
    if not Path(args.runs).is_dir():
        raise ParameterError(f'runs: {args.runs} is not a folder')
    from .analysis import find_bags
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


def command_pidoc_info(args):
    from ament_index_python.packages import get_package_share_directory

    from vdp_pidoc.checkpoint import describe, load
    paths = args.checkpoints or sorted(
        Path(get_package_share_directory('vdp_pidoc'), 'checkpoints').glob('*.pt'))
    for path in paths:
        print(f'{path}: {describe(load(path)[1])}')
    return 0


def command_replay(args):
    from .replay import replay
    topics = args.topics.split(',') if args.topics else None
    count = replay(args.bag, args.rate, topics, args.wait_for)
    print(f'replay: {count} messages from {args.bag}')
    return 0


def command_switch(args):
    from .switch import switch_controller
    node = switch_controller(args.to, args.plant, args.timeout)
    print(f'switch: {node} commands {args.plant} from the next step')
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog='vdp', description='van der Pol control loop over ROS 2')
    commands = parser.add_subparsers(dest='command', required=True)
    run_parser = commands.add_parser('run', help='run one closed loop and record it to a bag')
    add_run_arguments(run_parser)
    run_parser.set_defaults(handler=command_run)

    train = commands.add_parser('train-pidoc', help='train a PIDOC network for one case')
    train.add_argument('--mu', type=number('mu', nonnegative=True), required=True)
    train.add_argument('--lam', type=number('lam', positive=True), required=True)
    train.add_argument('--t-end', type=number('t_end', positive=True), default=50.0)
    train.add_argument('--dt', type=number('dt', positive=True), default=0.01)
    train.add_argument('--out', help='checkpoint path (default runs/pidoc/pidoc_muM_lamL.pt)')
    train.add_argument('--max-iter', type=whole_number('max_iter'), default=200_000,
                       help="L-BFGS iteration cap (default the paper's 2e5)")
    train.add_argument('--seed', type=int, default=0)
    train.add_argument('--reduction', choices=('mean', 'sum'), default='mean',
                       help="'sum' reproduces the reference code")
    train.add_argument('--ic-target', choices=('desired', 'plant'), default='desired',
                       help="x(0) = x_d(0) (paper) or x(0) = 1 (reference code)")
    train.add_argument('--adam-steps', type=int, default=0, help='Adam warm-start steps')
    train.add_argument('--plateau-window', type=whole_number('plateau_window', 0, 100), default=0,
                       metavar='N', help='converged when the loss fell by less than '
                       '--plateau-rtol over the last N iterations (a multiple of 100; '
                       'default 0: off, only the paper\'s ftol/gtol test)')
    train.add_argument('--plateau-rtol', type=number('plateau_rtol', positive=True),
                       default=1e-3, help='relative fall of the plateau test (default 1e-3)')
    train.add_argument('--max-time', type=number('max_time', nonnegative=True), default=0.0,
                       metavar='S', help='stop after S seconds of this sitting (default: none)')
    train.add_argument('--compile', action='store_true',
                       help='torch.compile the loss: ~2.6x faster, ~25 s to compile, '
                       'needs a C++ compiler')
    train.add_argument('--precision', choices=('float64', 'float32'), default='float64',
                       help="float32 as the reference code's TensorFlow 1 (default float64)")
    train.add_argument('--threads', type=int, default=0, help='torch threads (default all)')
    train.add_argument('--init', metavar='CHECKPOINT',
                       help='continue the training of this checkpoint (same case)')
    train.add_argument('--quiet', action='store_true', help='no progress bar')
    train.set_defaults(handler=command_train_pidoc)

    sweep = commands.add_parser('sweep', help="run a grid of cases into bags, in parallel")
    sweep.add_argument('--grid', default='paper',
                       help="'paper' (the paper's 10 cases) or a YAML grid file")
    sweep.add_argument('--controllers', help='comma-separated, default ff,fb,c,pidoc')
    sweep.add_argument('--mu', type=number_list('mu'), help='comma-separated mu values')
    sweep.add_argument('--lam', type=number_list('lam'), help='comma-separated L values')
    sweep.add_argument('--t-end', type=number('t_end', positive=True))
    sweep.add_argument('--vary', type=vary_axis, action='append', default=[],
                       metavar='AXIS=V1,V2', help='also vary noise_std, noise_seed, model_mu, '
                       'disturbance, gains or mode (repeatable; every combination runs)')
    sweep.add_argument('--jobs', type=whole_number('jobs'), help='parallel runs (default: cores)')
    sweep.add_argument('--quiet', action='store_true', help='no progress bar')
    sweep.add_argument('--out', required=True, help='folder of the bags and index.csv')
    sweep.set_defaults(handler=command_sweep)

    analyze = commands.add_parser('analyze', help='tables, figures and report from bags')
    analyze.add_argument('runs', help='folder of bags (a sweep\'s --out)')
    analyze.add_argument('--out', help='report folder (default report/<name of runs>)')
    analyze.set_defaults(handler=command_analyze)

    replay = commands.add_parser('replay', help='republish a recorded run with /clock')
    replay.add_argument('bag', help='the rosbag2 directory to play')
    replay.add_argument('--rate', type=number('rate', nonnegative=True), default=1.0,
                        help='times real time (default 1; 0 = as fast as possible)')
    replay.add_argument('--topics', help='comma-separated topics (default all)')
    replay.add_argument('--wait-for', type=int, default=0, metavar='N',
                        help='wait until every topic has N subscribers before playing')
    replay.set_defaults(handler=command_replay)

    switch_parser = commands.add_parser(
        'switch', help='make another controller active in a running loop (this ROS domain)')
    switch_parser.add_argument('to', help='ff, fb, c, pidoc, or a controller node name')
    switch_parser.add_argument('--plant', default='/plant', help='the plant node (default /plant)')
    switch_parser.add_argument('--timeout', type=number('timeout', positive=True), default=5.0)
    switch_parser.set_defaults(handler=command_switch)
    info = commands.add_parser('pidoc-info', help='how PIDOC checkpoints were trained')
    info.add_argument('checkpoints', nargs='*', metavar='CHECKPOINT',
                      help='checkpoint files (default: the shipped networks)')
    info.set_defaults(handler=command_pidoc_info)
    return parser


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)  # stop the children as on Ctrl-C
    try:
        return args.handler(args)
    except ParameterError as error:
        print(f'vdp {args.command}: error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'vdp {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
