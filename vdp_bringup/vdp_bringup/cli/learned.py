"""`vdp train-pidoc` and `vdp pidoc-info`: PIDOC's own verbs, from vdp_pidoc.commands."""

from types import SimpleNamespace

from vdp_pidoc import commands

TRAIN = SimpleNamespace(NAME='train-pidoc', HELP='train a PIDOC network for one case',
                        add_arguments=commands.add_train_arguments, main=commands.train_command)
INFO = SimpleNamespace(NAME='pidoc-info', HELP='how PIDOC checkpoints were trained',
                       add_arguments=commands.add_info_arguments, main=commands.info_command)
