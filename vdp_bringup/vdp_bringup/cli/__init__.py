"""vdp: the project's command line, one module per verb.

  vdp run --controller ff --mu 1 --lam 5 --bag runs/ff

Bad input exits 2 with one line naming the parameter, a failure at run time exits 1
with its cause, Ctrl-C or SIGTERM exits 130.
"""

import argparse
import signal
import sys

from vdp_plant.errors import VdpError
from vdp_plant.interrupts import interrupt_on
from vdp_plant.perturbations import check_perturbation_plugins

from ..controllers import check_plugins
from . import (
    analyze,
    check_controller,
    cluster_certs,
    learned,
    new_controller,
    new_perturbation,
    replay,
    run,
    show,
    sweep,
    switch,
)

VERBS = (run, show, learned.TRAIN_PIDOC, learned.TRAIN_DPC, learned.TRAIN_RL, sweep, analyze,
         replay, switch, learned.PIDOC_INFO, learned.DPC_INFO, learned.RL_INFO, cluster_certs,
         new_controller, new_perturbation, check_controller)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='vdp', description='van der Pol control loop over ROS 2')
    commands = parser.add_subparsers(dest='command', required=True)
    for verb in VERBS:
        sub = commands.add_parser(verb.NAME, help=verb.HELP)
        verb.add_arguments(sub)
        sub.set_defaults(handler=verb.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()  # its options come from the loop variables, plugins' too
    except VdpError as error:
        print(f'vdp: error: {error}', file=sys.stderr)
        return error.exit_code
    args = parser.parse_args(argv)
    # SIGTERM stops the children as Ctrl-C does; neither cuts a bag's write in two.
    interrupt_on(signal.SIGTERM, signal.SIGINT)
    try:
        check_plugins()
        check_perturbation_plugins()
        return args.handler(args)
    except VdpError as error:
        print(f'vdp {args.command}: error: {error}', file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print(f'vdp {args.command}: interrupted', file=sys.stderr)
        return 130
