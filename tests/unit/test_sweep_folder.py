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


class ReleasedFuture:
    """A run's finished future that, once collected, is released: cancelled from then
    on, as a Dask future whose last reference has gone."""

    def __init__(self):
        self.released = False

    def done(self):
        return True

    def cancelled(self):
        return self.released


class CollectedThenInterrupted:
    """A runner whose one run's bag is written into place as it is collected, and a
    Ctrl-C comes (the vdp command's handler) just after its future is released: a sweep
    on a cluster once kept such a bag without its row in the index."""

    def __init__(self, jobs, fresh_processes):
        pass

    def submit(self, config):
        return ReleasedFuture()

    def as_completed(self, futures):
        return iter(futures)

    def collect(self, future, bag):
        import os
        import signal

        from vdp_bringup.launcher.result import RunResult
        os.makedirs(bag)
        future.released = True
        os.kill(os.getpid(), signal.SIGINT)
        return RunResult(status='finished', reason='', steps=3, wall_s=0.1, bag=bag,
                         returncodes={})

    def stop(self, futures):
        pass

    def close(self):
        pass


def test_a_ctrl_c_as_a_bag_is_written_into_place_keeps_its_row(tmp_path, monkeypatch):
    import csv
    import signal

    from vdp_bringup.study import Case
    from vdp_plant.interrupts import interrupt
    monkeypatch.setattr(sweep, 'LocalRunner', CollectedThenInterrupted)
    previous = signal.signal(signal.SIGINT, interrupt)  # as the vdp command's
    try:
        with pytest.raises(KeyboardInterrupt):
            sweep.sweep(sweep.SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'],
                                        t_end=1.0), tmp_path, progress=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    with open(tmp_path / 'index.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert [p.name for p in tmp_path.iterdir() if p.is_dir()] == ['ff_mu1_lam5']
    assert [(row['name'], row['status']) for row in rows] == [('ff_mu1_lam5', 'finished')]
