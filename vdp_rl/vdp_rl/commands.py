"""The RL baseline's training verb of the `vdp` command, `train-rl` (its `rl-info` reads
the checkpoint module).  It lives with the policy; the command line above registers it.
torch and stable-baselines3 are imported only when it runs."""

from vdp_plant.arguments import number, run_parameter, whole_number

# The options of RlConfig that `train-rl` takes, by their RlConfig names.
TRAINING_OPTIONS = ('steps', 'episode_steps', 'batch', 'learning_rate', 'gamma', 'train_freq',
                    'gradient_steps', 'width', 'depth', 'validate_every')


def add_train_arguments(train):
    train.add_argument('--dt', type=run_parameter('dt'), default=0.01)
    train.add_argument('--out', default='runs/rl/rl_conditioned.pt', help='checkpoint path '
                       '(default runs/rl/rl_conditioned.pt)')
    train.add_argument('--steps', type=whole_number('steps', 1),
                       help='environment steps (default 400000)')
    train.add_argument('--episode-steps', type=whole_number('episode_steps', 1),
                       help='steps of a training episode (default 2000: 20 s)')
    train.add_argument('--batch', type=whole_number('batch', 1), help='default 256')
    train.add_argument('--learning-rate', type=number('learning_rate', positive=True),
                       help="Adam's at the start, decayed linearly to a tenth by the end "
                       '(default 3e-4)')
    train.add_argument('--gamma', type=number('gamma', positive=True), help='default 0.98')
    train.add_argument('--train-freq', type=whole_number('train_freq', 1),
                       help='environment steps between updates (default 4)')
    train.add_argument('--gradient-steps', type=whole_number('gradient_steps', 1),
                       help='updates each time (default 1)')
    train.add_argument('--width', type=whole_number('width', 1), help='default 64')
    train.add_argument('--depth', type=whole_number('depth', 1), help='default 2')
    train.add_argument('--validate-every', type=whole_number('validate_every', 1),
                       help='environment steps between validations (default 20000)')
    train.add_argument('--seed', type=int, default=0)
    train.add_argument('--max-time', type=number('max_time', nonnegative=True), default=0.0,
                       metavar='S', help='stop after S seconds (default: none)')
    train.add_argument('--threads', type=whole_number('threads', 1), default=1,
                       help='torch threads (default 1: the networks are small)')
    train.add_argument('--quiet', action='store_true', help='no progress bar')


def train_command(args):
    from vdp_plant.progress import progress_bar

    from .checkpoint import save
    from .training import RlConfig, train
    chosen = {name: getattr(args, name) for name in TRAINING_OPTIONS
              if getattr(args, name) is not None}
    if 'learning_rate' in chosen:
        chosen['learning_rate_end'] = chosen['learning_rate'] / 10.0
    config = RlConfig(dt=args.dt, seed=args.seed, max_time_s=args.max_time,
                      threads=args.threads, **chosen)
    bar = progress_bar(config.steps, 'RL (SAC) conditioned', 'step', disable=args.quiet)

    def progress(steps, best, elapsed):
        bar.update(steps - bar.n)
        bar.set_postfix({'validation': f'{best:.3e}'}, refresh=False)
    result = train(config, progress)
    bar.close()
    save(args.out, result.policy, result.metadata)
    meta = result.metadata
    print(f"{meta['stop']}: {meta['env_steps']} steps in {meta['wall_s']:.1f} s "
          f"(validation error {meta['validation_error']:.4e} of L); saved {args.out}")
    return 0
