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


class TaskFuture:
    """A finished task's future as a cluster gives it: its result (a finished run and its
    bag's files) until it is released, cancelled from then on; a Ctrl-C (the vdp
    command's handler) comes as it is released."""

    def __init__(self, config):
        from vdp_bringup.launcher.result import RunResult
        self.released = False
        self.run = RunResult(status='finished', reason='', steps=3, wall_s=0.1,
                             bag=config.bag, returncodes={})

    def done(self):
        return True

    def cancelled(self):
        return self.released

    def result(self):
        assert not self.released, 'a released future has no result'
        return self.run, {'run.mcap': b'a bag'}, {}

    def release(self):
        import os
        import signal
        self.released = True
        os.kill(os.getpid(), signal.SIGINT)


class InterruptedCluster:
    """The cluster runner's own collect and release, its tasks' futures TaskFutures."""

    def __init__(self, jobs, fresh_processes):
        from vdp_bringup.cluster import ClusterRunner
        self.collect, self.release = ClusterRunner.collect, ClusterRunner.release

    def submit(self, config):
        return TaskFuture(config)

    def as_completed(self, futures):
        return iter(futures)

    def stop(self, futures):
        pass

    def close(self):
        pass


def test_a_ctrl_c_as_a_runs_future_is_released_keeps_its_bag_and_its_row(tmp_path,
                                                                         monkeypatch):
    """A sweep on a cluster once kept such a run's bag without its row in the index: the
    future was released as its bag was written, and the Ctrl-C handler skips a released
    one."""
    import csv
    import signal

    from vdp_bringup.study import Case
    from vdp_plant.interrupts import interrupt
    monkeypatch.setattr(sweep, 'LocalRunner', InterruptedCluster)
    previous = signal.signal(signal.SIGINT, interrupt)  # as the vdp command's
    try:
        with pytest.raises(KeyboardInterrupt):
            sweep.sweep(sweep.SweepSpec(cases=[Case(1.0, 5.0)], controllers=['ff'],
                                        t_end=1.0), tmp_path, progress=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    with open(tmp_path / 'index.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert (tmp_path / 'ff_mu1_lam5' / 'run.mcap').read_bytes() == b'a bag'
    assert [(row['name'], row['status']) for row in rows] == [('ff_mu1_lam5', 'finished')]
