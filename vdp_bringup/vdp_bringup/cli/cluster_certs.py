"""`vdp cluster-certs DIR`: a self-signed TLS set for a lab's Dask cluster."""

from vdp_plant.arguments import whole_number

NAME = 'cluster-certs'
HELP = "make a CA and TLS certificates for a cluster's scheduler, workers and client"


def add_arguments(parser):
    parser.add_argument('out', help='new (or empty) folder for the set')
    parser.add_argument('--host', action='append', default=[], metavar='NAME_OR_IP',
                        help='a host the scheduler or a worker runs on, for the '
                        "certificates' names (repeatable; this host and localhost always)")
    parser.add_argument('--days', type=whole_number('days'), default=365,
                        help='validity in days (default 365)')


def main(args):
    from ..cluster_tls import write_certs
    config = write_certs(args.out, args.host, args.days)
    print(f'cluster-certs: a CA, keys and certificates for scheduler, worker and client in '
          f'{config.parent}; on every machine of the cluster, with the folder copied there: '
          f'export DASK_CONFIG={config.parent}, then dask scheduler, dask worker tls://HOST:8786 '
          f'and vdp sweep --scheduler tls://HOST:8786')
    return 0
