"""PIDOC's training verb of the `vdp` command, `train-pidoc` (its `pidoc-info` reads the
checkpoint module).  It lives with PIDOC; the command line above registers it.  torch is
imported only when it runs."""

from vdp_plant.arguments import number, run_parameter, whole_number


def add_train_arguments(train):
    train.add_argument('--mu', type=run_parameter('mu'), required=True)
    train.add_argument('--lam', type=run_parameter('lam'), required=True)
    train.add_argument('--t-end', type=run_parameter('t_end'), default=50.0)
    train.add_argument('--dt', type=run_parameter('dt'), default=0.01)
    train.add_argument('--out', help='checkpoint path (default runs/pidoc/pidoc_muM_lamL.pt)')
    train.add_argument('--max-iter', type=whole_number('max_iter'), default=200_000,
                       help="L-BFGS iteration cap (default the paper's 2e5)")
    train.add_argument('--seed', type=int, default=0)
    # The choices repeat training.py's constants, so that building the parser needs no torch.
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


def continued_checkpoint(path, config):
    """(network, metadata) of the checkpoint at `path`, refused if it is of another case."""
    from .checkpoint import CheckpointError, load
    init = load(path, architecture=[1] + [config.width] * config.depth + [1])
    case = init[1]['case']
    if (case['mu'], case['lam'], case['t_end'], case['dt']) != \
            (config.mu, config.lam, config.t_end, config.dt):
        raise CheckpointError(f'checkpoint: {path} was trained for another case: {case}')
    return init


def train_command(args):
    import torch

    from vdp_plant.progress import progress_bar

    from .checkpoint import checkpoint_name, save
    from .training import TrainConfig, train
    if args.threads:
        torch.set_num_threads(args.threads)
    config = TrainConfig(mu=args.mu, lam=args.lam, t_end=args.t_end, dt=args.dt,
                         max_iter=args.max_iter, seed=args.seed, reduction=args.reduction,
                         ic_target=args.ic_target, adam_steps=args.adam_steps,
                         plateau_window=args.plateau_window, plateau_rtol=args.plateau_rtol,
                         max_time_s=args.max_time, compile=args.compile,
                         precision=args.precision)
    out = args.out or f'runs/pidoc/{checkpoint_name(args.mu, args.lam)}'
    init = continued_checkpoint(args.init, config) if args.init else None
    bar = progress_bar(args.max_iter, f'PIDOC mu={args.mu:g} L={args.lam:g}', 'iteration',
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
