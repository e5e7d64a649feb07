"""DPC's training verb of the `vdp` command, `train-dpc` (its `dpc-info` reads the
checkpoint module).  It lives with DPC; the command line above registers it.  torch is
imported only when it runs."""

from vdp_plant.arguments import number, run_parameter, whole_number


def add_train_arguments(train):
    train.add_argument('--mu', type=run_parameter('mu'), help='the case (not with --conditioned)')
    train.add_argument('--lam', type=run_parameter('lam'))
    train.add_argument('--conditioned', action='store_true',
                       help='the one policy for every case, conditioned on (mu, L) and trained '
                       'on loops with model error, noise, delay and force limits (docs/dpc.md); '
                       'defaults: 3000 iterations of 384 rollouts x 60 steps, depth 3')
    train.add_argument('--dt', type=run_parameter('dt'), default=0.01)
    train.add_argument('--out', help='checkpoint path (default runs/dpc/dpc_muM_lamL.pt, or '
                       'runs/dpc/dpc_conditioned.pt)')
    train.add_argument('--iterations', type=whole_number('iterations', 1),
                       help='Adam iterations (default 1000)')
    train.add_argument('--horizon', type=whole_number('horizon', 1),
                       help='rollout horizon, steps (default 50)')
    train.add_argument('--batch', type=whole_number('batch', 1),
                       help='rollouts per iteration (default 256)')
    train.add_argument('--learning-rate', type=number('learning_rate', positive=True),
                       help='Adam\'s initial learning rate (default 3e-3)')
    train.add_argument('--width', type=whole_number('width', 1), help='default 64')
    train.add_argument('--depth', type=whole_number('depth', 1), help='default 2')
    train.add_argument('--seed', type=int, default=0)
    train.add_argument('--max-time', type=number('max_time', nonnegative=True), default=0.0,
                       metavar='S', help='stop after S seconds (default: none)')
    train.add_argument('--threads', type=whole_number('threads', 0), default=1,
                       help='torch threads (default 1: the batch is small; 0: all)')
    train.add_argument('--quiet', action='store_true', help='no progress bar')


TRAINING_OPTIONS = ('iterations', 'horizon', 'batch', 'learning_rate', 'width', 'depth')


def train_command(args):
    import torch

    from vdp_plant.errors import ParameterError
    from vdp_plant.progress import progress_bar

    from .checkpoint import CONDITIONED_NAME, checkpoint_name, save
    from .conditioned import ConditionedConfig, train_conditioned
    from .training import DpcConfig, train
    case_given = [value is not None for value in (args.mu, args.lam)]
    if any(case_given) if args.conditioned else not all(case_given):
        raise ParameterError('mu: give --mu and --lam for a case, or --conditioned alone')
    if args.threads:
        torch.set_num_threads(args.threads)
    chosen = {name: getattr(args, name) for name in TRAINING_OPTIONS
              if getattr(args, name) is not None}
    common = {'dt': args.dt, 'seed': args.seed, 'max_time_s': args.max_time, **chosen}
    if args.conditioned:
        config, trainer = ConditionedConfig(**common), train_conditioned
        out, title = args.out or f'runs/dpc/{CONDITIONED_NAME}', 'DPC conditioned'
    else:
        config, trainer = DpcConfig(mu=args.mu, lam=args.lam, **common), train
        out = args.out or f'runs/dpc/{checkpoint_name(args.mu, args.lam)}'
        title = f'DPC mu={args.mu:g} L={args.lam:g}'
    bar = progress_bar(config.iterations, title, 'iteration', disable=args.quiet)

    def progress(iteration, loss, best, elapsed):
        bar.update(iteration - bar.n)
        bar.set_postfix({'loss': f'{loss:.3e}', 'validation': f'{best:.3e}'}, refresh=False)
    result = trainer(config, progress)
    bar.close()
    save(out, result.policy, result.metadata)
    meta = result.metadata
    print(f"{meta['stop']}: {meta['iterations']} iterations in {meta['wall_s']:.1f} s "
          f"(validation loss {meta['validation_loss']:.4e}); saved {out}")
    return 0
