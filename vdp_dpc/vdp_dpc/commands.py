"""DPC's verbs of the `vdp` command: `train-dpc` and `dpc-info`.  They live with DPC; the
command line above registers them.  torch is imported only when one runs."""

from vdp_plant.arguments import number, run_parameter, whole_number


def add_train_arguments(train):
    train.add_argument('--mu', type=run_parameter('mu'), required=True)
    train.add_argument('--lam', type=run_parameter('lam'), required=True)
    train.add_argument('--dt', type=run_parameter('dt'), default=0.01)
    train.add_argument('--out', help='checkpoint path (default runs/dpc/dpc_muM_lamL.pt)')
    train.add_argument('--iterations', type=whole_number('iterations', 1), default=1000,
                       help='Adam iterations (default 1000)')
    train.add_argument('--horizon', type=whole_number('horizon', 1), default=50,
                       help='rollout horizon, steps (default 50)')
    train.add_argument('--batch', type=whole_number('batch', 1), default=256,
                       help='rollouts per iteration (default 256)')
    train.add_argument('--learning-rate', type=number('learning_rate', positive=True),
                       default=3e-3, help='Adam\'s initial learning rate (default 3e-3)')
    train.add_argument('--width', type=whole_number('width', 1), default=64)
    train.add_argument('--depth', type=whole_number('depth', 1), default=2)
    train.add_argument('--seed', type=int, default=0)
    train.add_argument('--max-time', type=number('max_time', nonnegative=True), default=0.0,
                       metavar='S', help='stop after S seconds (default: none)')
    train.add_argument('--threads', type=whole_number('threads', 0), default=1,
                       help='torch threads (default 1: the batch is small; 0: all)')
    train.add_argument('--quiet', action='store_true', help='no progress bar')


def train_command(args):
    import torch

    from vdp_plant.progress import progress_bar

    from .checkpoint import checkpoint_name, save
    from .training import DpcConfig, train
    if args.threads:
        torch.set_num_threads(args.threads)
    config = DpcConfig(mu=args.mu, lam=args.lam, dt=args.dt, iterations=args.iterations,
                       horizon=args.horizon, batch=args.batch,
                       learning_rate=args.learning_rate, width=args.width, depth=args.depth,
                       seed=args.seed, max_time_s=args.max_time)
    out = args.out or f'runs/dpc/{checkpoint_name(args.mu, args.lam)}'
    bar = progress_bar(args.iterations, f'DPC mu={args.mu:g} L={args.lam:g}', 'iteration',
                       disable=args.quiet)

    def progress(iteration, loss, best, elapsed):
        bar.update(iteration - bar.n)
        bar.set_postfix({'loss': f'{loss:.3e}', 'validation': f'{best:.3e}'}, refresh=False)
    result = train(config, progress)
    bar.close()
    save(out, result.policy, result.metadata)
    meta = result.metadata
    print(f"{meta['stop']}: {meta['iterations']} iterations in {meta['wall_s']:.1f} s "
          f"(validation loss {meta['validation_loss']:.4e}); saved {out}")
    return 0


def add_info_arguments(info):
    info.add_argument('checkpoints', nargs='*', metavar='CHECKPOINT',
                      help='checkpoint files (default: the shipped policies)')


def info_command(args):
    from vdp_controllers.learned_checkpoint import print_descriptions, shipped_folder

    from .checkpoint import describe, load
    return print_descriptions(args.checkpoints, shipped_folder('vdp_dpc'),
                              lambda path: load(path)[1], describe)
