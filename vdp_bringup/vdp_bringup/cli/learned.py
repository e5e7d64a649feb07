"""The learned controllers' own verbs, `vdp train-pidoc`, `pidoc-info`, `train-dpc`,
`dpc-info`, `train-rl` and `rl-info`, from each package's commands module; the command
line registers them."""

from types import SimpleNamespace

from vdp_dpc import commands as dpc_commands
from vdp_pidoc import commands as pidoc_commands
from vdp_rl import commands as rl_commands


def verbs(commands, name, trained):
    """(train, info) verbs of a learned controller's `commands` module."""
    return (SimpleNamespace(NAME=f'train-{name}', HELP=f'train {trained}',
                            add_arguments=commands.add_train_arguments,
                            main=commands.train_command),
            SimpleNamespace(NAME=f'{name}-info', HELP=f'how {name.upper()} checkpoints were '
                            'trained', add_arguments=commands.add_info_arguments,
                            main=commands.info_command))


TRAIN_PIDOC, PIDOC_INFO = verbs(pidoc_commands, 'pidoc', 'a PIDOC network for one case')
TRAIN_DPC, DPC_INFO = verbs(dpc_commands, 'dpc', 'a DPC policy for one case, or conditioned')
TRAIN_RL, RL_INFO = verbs(rl_commands, 'rl', 'the model-free SAC policy, conditioned on (mu, L)')
