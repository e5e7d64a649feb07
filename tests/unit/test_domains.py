"""A ROS domain leased on this host is leased to no other process here, whatever its
TMPDIR (a batch scheduler gives each job one of its own) and whoever its user."""

import os
import stat
import subprocess
import sys

from vdp_bringup.launcher import domains

# Tries to lease the domain argv[1]; prints what it is told.
OTHER = '''
import sys
from vdp_bringup.launcher.domains import domain_lease
from vdp_plant.errors import ParameterError
try:
    with domain_lease(int(sys.argv[1])):
        print('leased')
except ParameterError as error:
    print(error)
'''


def lease_in_another_process(domain, tmpdir):
    """What a process whose TMPDIR is `tmpdir` is told when it leases `domain`."""
    return subprocess.run([sys.executable, '-c', OTHER, str(domain)], capture_output=True,
                          text=True, env=dict(os.environ, TMPDIR=str(tmpdir)),
                          timeout=60).stdout.strip()


def test_a_process_with_a_tmpdir_of_its_own_is_refused_a_held_domain(tmp_path):
    with domains.domain_lease() as held:
        assert lease_in_another_process(held, tmp_path) == \
            f'domain_id: {held} is held by another run on this host'
    assert lease_in_another_process(held, tmp_path) == 'leased'


def test_the_leases_folder_is_open_to_every_user():
    with domains.domain_lease():
        assert stat.S_IMODE(domains.LEASES.stat().st_mode) == 0o1777
