"""The learned controllers' own verbs, `vdp train-pidoc`, `pidoc-info`, `train-dpc` and
`dpc-info`, from each package's commands module; the command line registers them."""

from types import SimpleNamespace

from vdp_dpc import commands as dpc_commands
from vdp_pidoc import commands as pidoc_commands


def verbs(commands, name, trained):
    """(train, info) verbs of a learned controller's `commands` module."""
    return (SimpleNamespace(NAME=f'train-{name}', HELP=f'train a {trained} for one case',
                            add_arguments=commands.add_train_arguments,
                            main=commands.train_command),
            SimpleNamespace(NAME=f'{name}-info', HELP=f'how {name.upper()} checkpoints were '
                            'trained', add_arguments=commands.add_info_arguments,
                            main=commands.info_command))


TRAIN_PIDOC, PIDOC_INFO = verbs(pidoc_commands, 'pidoc', 'PIDOC network')
TRAIN_DPC, DPC_INFO = verbs(dpc_commands, 'dpc', 'DPC policy')
