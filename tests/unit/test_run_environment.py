"""The environment a run's processes get (docs/faults.md, docs/benchmark.md): the run's
own domain, discovery on this host, and the loop's variables unless the user set them."""

from vdp_bringup.launcher.executables import (
    BLAS_THREADS_VARIABLE,
    DDS_PROFILES_VARIABLE,
    dds_profiles,
)
from vdp_bringup.launcher.start import run_environment


def test_a_run_gets_its_domain_localhost_the_loops_dds_settings_and_one_blas_thread(
        monkeypatch):
    monkeypatch.delenv(DDS_PROFILES_VARIABLE, raising=False)
    monkeypatch.delenv(BLAS_THREADS_VARIABLE, raising=False)
    monkeypatch.setenv('ROS_LOCALHOST_ONLY', '1')  # Jazzy's older variable: left out
    env = run_environment(17)
    assert env['ROS_DOMAIN_ID'] == '17'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env
    assert env[DDS_PROFILES_VARIABLE] == dds_profiles()
    assert env[BLAS_THREADS_VARIABLE] == '1'


def test_the_users_own_dds_settings_and_blas_threads_are_kept(monkeypatch, tmp_path):
    monkeypatch.setenv(DDS_PROFILES_VARIABLE, str(tmp_path / 'mine.xml'))
    monkeypatch.setenv(BLAS_THREADS_VARIABLE, '4')
    env = run_environment(3)
    assert env[DDS_PROFILES_VARIABLE] == str(tmp_path / 'mine.xml')
    assert env[BLAS_THREADS_VARIABLE] == '4'
