"""The TLS set of `vdp cluster-certs` and the client's security, without a cluster (the
cluster itself: tests/ros/test_cluster.py)."""

import stat

import dask
import distributed  # noqa: F401 - registers its configuration's defaults before any is set
import pytest
import yaml
from cryptography import x509

from vdp_bringup.cluster_tls import (
    CA_FILE,
    CONFIG_FILE,
    ROLES,
    client_security,
    dask_tls_settings,
    write_certs,
)
from vdp_plant.errors import ParameterError


def load(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_every_role_gets_a_key_only_its_owner_reads_and_a_certificate_of_the_one_ca(tmp_path):
    config = write_certs(tmp_path / 'set', ['node-a', '10.0.0.7'], days=30)
    ca = load(tmp_path / 'set' / CA_FILE)
    for role in ROLES:
        cert = load(tmp_path / 'set' / f'{role}.pem')
        cert.verify_directly_issued_by(ca)  # raises if another CA signed it
        names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        assert {'node-a', 'localhost'} <= set(names.get_values_for_type(x509.DNSName))
        assert '10.0.0.7' in {str(ip) for ip in names.get_values_for_type(x509.IPAddress)}
        assert (cert.not_valid_after_utc - cert.not_valid_before_utc).days == 30
        mode = stat.S_IMODE((tmp_path / 'set' / f'{role}-key.pem').stat().st_mode)
        assert mode == 0o600
    assert sorted(p.name for p in (tmp_path / 'set').iterdir()) == sorted(
        [CA_FILE, CONFIG_FILE] + [f'{r}{s}.pem' for r in ROLES for s in ('', '-key')])
    comm = yaml.safe_load(config.read_text())['distributed']['comm']
    assert comm['require-encryption'] is True and comm['default-scheme'] == 'tls'
    assert comm['tls']['client']['cert'] == str(tmp_path / 'set' / 'client.pem')


def test_a_set_is_never_overwritten_nor_made_for_no_time(tmp_path):
    write_certs(tmp_path / 'set', [])
    before = (tmp_path / 'set' / CA_FILE).read_bytes()
    with pytest.raises(ParameterError, match=r'^out: .* is not empty; choose a new folder'):
        write_certs(tmp_path / 'set', [])
    assert (tmp_path / 'set' / CA_FILE).read_bytes() == before
    with pytest.raises(ParameterError, match=r'^days: must be a whole number >= 1, got 0$'):
        write_certs(tmp_path / 'new', [], days=0)


def test_the_client_takes_its_certificates_from_dasks_configuration(tmp_path):
    write_certs(tmp_path / 'set', [])
    with dask.config.set({'distributed.comm.tls.ca-file': None,
                          'distributed.comm.tls.client.cert': None,
                          'distributed.comm.require-encryption': None}):
        with pytest.raises(ParameterError, match="tls://h:1 needs this client's TLS "
                                                 'certificates: export DASK_CONFIG=DIR'):
            client_security('tls://h:1')
        assert client_security('tcp://h:1').tls_client_cert is None
    with dask.config.set(dask_tls_settings(tmp_path / 'set')):
        assert client_security('tls://h:1').tls_client_cert == str(tmp_path / 'set' / 'client.pem')
        with pytest.raises(ParameterError, match='requires encryption .* name the scheduler as '
                                                 'tls://h:1$'):
            client_security('tcp://h:1')
