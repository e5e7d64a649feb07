"""A sweep's folder is its own while it runs (sweep.written_by_this_sweep)."""

import errno

import pytest

from vdp_bringup import sweep
from vdp_plant.errors import ParameterError


def test_a_folder_held_is_refused_to_a_second_holder_in_one_line(tmp_path):
    with sweep.written_by_this_sweep(tmp_path):
        with pytest.raises(ParameterError) as refused, sweep.written_by_this_sweep(tmp_path):
            pass
    assert str(refused.value) == (f'out: {tmp_path} is being written by another sweep; '
                                  'wait for it to end, or give another folder')
    with sweep.written_by_this_sweep(tmp_path):  # given back
        pass


def test_a_file_system_that_cannot_lock_a_folder_leaves_the_sweep_to_run(tmp_path,
                                                                         monkeypatch):
    def no_locks(fd, operation):
        raise OSError(errno.ENOLCK, 'No locks available')
    monkeypatch.setattr(sweep.fcntl, 'flock', no_locks)
    with sweep.written_by_this_sweep(tmp_path):
        pass
