"""`vdp check-controller NAME`: put a controller through the loop's contract."""

NAME = 'check-controller'
HELP = "put a controller (built-in, plugin, or external node) through the loop's contract"


def add_arguments(parser):
    parser.add_argument('name', help='a controller: ff, c, ..., a plugin, or external')
    parser.add_argument('--controller-cmd', default='', metavar='COMMAND',
                        help='with external: the command that starts the node')


def main(args):
    import shutil

    from ..conformance import check_controller
    checks, folder = check_controller(args.name, args.controller_cmd)
    for check in checks:
        print(check.line(), flush=True)
    failed = [check for check in checks if check.ok is False]
    if failed:
        print(f'check-controller: {len(failed)} of {len(checks)} checks failed; the '
              f"controller's logs and the runs' bags in {folder}")
        return 1
    shutil.rmtree(folder, ignore_errors=True)
    print(f"check-controller: {args.name}: every check passed "
          f"({sum(c.ok is None for c in checks)} skipped)")
    return 0
