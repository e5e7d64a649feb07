"""A cluster only its owner can use: Dask's own TLS, with a certificate set for a lab.

`tcp://` Dask accepts any client, and a client can run any code on the workers.  Over
`tls://` the scheduler, the workers and the client each present a certificate signed by
one CA and accept only peers that do (mutual TLS, Dask's `Security`).  `write_certs`
makes such a set with `cryptography` (a CA and a key and certificate per role) and a Dask
configuration file naming them, so that `DASK_CONFIG=DIR` is all a scheduler, a worker
or `vdp sweep` needs.  The CA's key is not kept: a new set replaces a lost or leaked one.
"""

import datetime
import ipaddress
import os
import socket
from pathlib import Path

import yaml

from vdp_plant.errors import ParameterError

ROLES = ('scheduler', 'worker', 'client')
CA_FILE = 'ca.pem'
CONFIG_FILE = 'dask-tls.yaml'
DEFAULT_DAYS = 365


def cert_file(role: str) -> str:
    return f'{role}.pem'


def key_file(role: str) -> str:
    return f'{role}-key.pem'


def dask_tls_settings(folder: Path) -> dict:
    """Dask's configuration for mutual TLS with the set in `folder`, as dotted keys (for
    dask.config.set): every connection encrypted, `tls://` the default scheme of
    `dask scheduler`."""
    folder = Path(folder).resolve()
    settings = {'distributed.comm.require-encryption': True,
                'distributed.comm.default-scheme': 'tls',
                'distributed.comm.tls.ca-file': str(folder / CA_FILE)}
    for role in ROLES:
        settings[f'distributed.comm.tls.{role}.cert'] = str(folder / cert_file(role))
        settings[f'distributed.comm.tls.{role}.key'] = str(folder / key_file(role))
    return settings


def dask_tls_config(folder: Path) -> dict:
    """dask_tls_settings as the nested mapping of a Dask configuration file."""
    config = {}
    for key, value in dask_tls_settings(folder).items():
        *parents, leaf = key.split('.')
        node = config
        for parent in parents:
            node = node.setdefault(parent, {})
        node[leaf] = value
    return config


def write_certs(folder: str | Path, hosts: list[str], days: int = DEFAULT_DAYS) -> Path:
    """A CA, a key and a certificate for each of ROLES valid for `hosts` (and this host),
    and CONFIG_FILE, into the new or empty `folder`; returns the config file's path."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    folder = Path(folder).resolve()
    if folder.exists() and any(folder.iterdir()):
        raise ParameterError(f'out: {folder} is not empty; choose a new folder (a set is '
                             'never overwritten)')
    if days < 1:
        raise ParameterError(f'days: must be a whole number >= 1, got {days}')
    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)

    def name(common):
        return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, 'vdp-control cluster'),
                          x509.NameAttribute(NameOID.COMMON_NAME, common)])

    def builder(subject, issuer, key):
        return (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer)
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(now - datetime.timedelta(minutes=5))
                .not_valid_after(now + datetime.timedelta(days=days)))

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = name('vdp-control cluster CA')
    ca = (builder(ca_name, ca_name, ca_key)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .sign(ca_key, hashes.SHA256()))
    (folder / CA_FILE).write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    names = [x509.IPAddress(ipaddress.ip_address(h)) if _is_ip(h) else x509.DNSName(h)
             for h in dict.fromkeys([*hosts, socket.gethostname(), 'localhost', '127.0.0.1'])]
    for role in ROLES:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (builder(name(f'vdp-{role}'), ca_name, key)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.SubjectAlternativeName(names), critical=False)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]),
                               critical=False)
                .sign(ca_key, hashes.SHA256()))
        (folder / cert_file(role)).write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        _write_private(folder / key_file(role), key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption()))
    config = folder / CONFIG_FILE
    config.write_text(yaml.safe_dump(dask_tls_config(folder), sort_keys=False))
    return config


def _is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _write_private(path: Path, data: bytes) -> None:
    """A key file only its owner may read."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, 'wb') as stream:
        stream.write(data)


def client_security(address: str):
    """Dask's Security of this client for `address`, from Dask's configuration; a
    ParameterError where a tls:// scheduler is named and no client certificate is set."""
    from distributed.security import Security
    security = Security()
    if address.startswith('tls://') and not (security.tls_ca_file and security.tls_client_cert):
        raise ParameterError(
            f'scheduler: {address} needs this client\'s TLS certificates: export '
            f'DASK_CONFIG=DIR, DIR made by `vdp cluster-certs DIR` (or set '
            f'distributed.comm.tls in Dask\'s configuration)')
    if address.startswith('tcp://') and security.require_encryption:
        raise ParameterError(f"scheduler: Dask's configuration requires encryption "
                             f'(distributed.comm.require-encryption): name the scheduler as '
                             f"tls://{address.partition('://')[2]}")
    return security
