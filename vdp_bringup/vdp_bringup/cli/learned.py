"""The learned controllers' own verbs, `vdp train-pidoc`, `pidoc-info`, `train-dpc`,
`dpc-info`, `train-rl` and `rl-info`, from each package's commands module; the command
line registers them."""

import importlib
from types import SimpleNamespace

from vdp_controllers.learned_checkpoint import print_descriptions, shipped_folder
from vdp_dpc import commands as dpc_commands
from vdp_pidoc import commands as pidoc_commands
from vdp_rl import commands as rl_commands

from ..controllers import BUILTIN


def verbs(commands, name, trained):
    """(train, info) verbs of a learned controller: `train-NAME` from its package's
    `commands` module, `NAME-info` from its checkpoint module (the registry's)."""
    spec = BUILTIN[name]

    def add_info_arguments(info):
        info.add_argument('checkpoints', nargs='*', metavar='CHECKPOINT',
                          help='checkpoint files (default: the shipped ones)')

    def info_command(args):
        loader = importlib.import_module(spec.checkpoints)
        return print_descriptions(args.checkpoints, shipped_folder(spec.package),
                                  lambda path: loader.read(path)[1], loader.describe)
    return (SimpleNamespace(NAME=f'train-{name}', HELP=f'train {trained}',
                            add_arguments=commands.add_train_arguments,
                            main=commands.train_command),
            SimpleNamespace(NAME=f'{name}-info', HELP=f'how {name.upper()} checkpoints were '
                            'trained', add_arguments=add_info_arguments, main=info_command))


TRAIN_PIDOC, PIDOC_INFO = verbs(pidoc_commands, 'pidoc', 'a PIDOC network for one case')
TRAIN_DPC, DPC_INFO = verbs(dpc_commands, 'dpc', 'a DPC policy for one case, or conditioned')
TRAIN_RL, RL_INFO = verbs(rl_commands, 'rl', 'the model-free SAC policy, conditioned on (mu, L)')
