"""The PIDOC node over DDS with a shipped network."""

import numpy as np
import torch

from vdp_pidoc.checkpoint import load
from vdp_pidoc.network import with_derivatives


def test_pidoc_node_over_dds_with_a_shipped_checkpoint(tmp_path):
    from vdp_bringup.analysis.records import read_run
    from vdp_bringup.launcher import RunConfig, run
    from vdp_pidoc.checkpoint import shipped_checkpoint

    result = run(RunConfig(bag=str(tmp_path / 'bag'), controller='pidoc', mu=1.0, lam=5.0))
    assert result.ok, result.summary()
    record = read_run(tmp_path / 'bag')
    assert len(record.t) == 5001 and record.counts['/vdp/reference'] == 5001
    # The command is the inverse dynamics of the recorded network trajectory, written out
    # here (off x_d, where x_d'' = -x_d would hide a sign) ...
    xp, vp, ap = record.xp, record.vp, record.ap
    assert np.max(np.abs(xp - 5.0 * np.sin(record.t))) > 0.01  # it is off the trajectory
    assert np.max(np.abs(record.force - (ap - 1.0 * (1.0 - xp ** 2) * vp + xp))) <= 1e-12
    # ... and that trajectory is the shipped network evaluated at each stamp.
    net, _ = load(shipped_checkpoint(1.0, 5.0))
    x, v, a = with_derivatives(net, torch.tensor(record.t).reshape(-1, 1))
    assert np.allclose(record.xp, x.detach().numpy().ravel(), rtol=1e-9, atol=1e-10)
    assert np.allclose(record.ap, a.detach().numpy().ravel(), rtol=1e-9, atol=1e-10)
    assert record.run_info['controller']['checkpoint'].endswith('pidoc_mu1_lam5.pt')


def test_pidoc_with_feedback_over_dds(tmp_path):
    """mode 'feedback': the inverse dynamics of the network's trajectory plus the FB law
    toward it, F = a_p - mu (1 - x_p^2) v_p + x_p - kd (v_p - v) - kp (x_p - x), with the
    gains the node announced (to full precision)."""
    from vdp_bringup.analysis.records import read_run
    from vdp_bringup.launcher import RunConfig, run

    config = RunConfig(bag=str(tmp_path / 'bag'), controller='pidoc', mu=1.0, lam=5.0,
                       t_end=5.0, params={'controller': {'mode': 'feedback'}})
    result = run(config)
    assert result.ok, result.summary()
    record = read_run(config.bag)
    gains = record.run_info['controller']['resolved_gains']
    kp, kd = gains['kp'], gains['kd']
    assert (round(kp, 5), round(kd, 6)) == (-2.68179, -0.414214)  # cooper2017 at mu = 1
    xp, vp, ap, x, v = record.xp, record.vp, record.ap, record.x, record.v
    want = ap - (1.0 - xp ** 2) * vp + xp - kd * (vp - v) - kp * (xp - x)
    assert len(record.t) == 501
    assert np.max(np.abs(record.force - want)) <= 1e-9
    assert np.max(np.abs(xp - x)) > 1e-3  # the feedback term was not zero
