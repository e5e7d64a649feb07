"""The PIDOC node over DDS with a shipped network."""

import numpy as np
import torch

from vdp_pidoc.checkpoint import load
from vdp_pidoc.network import with_derivatives


def test_pidoc_node_over_dds_with_a_shipped_checkpoint(tmp_path):
    from vdp_bringup.analysis.records import read_run
    from vdp_bringup.launcher import RunConfig, run
    from vdp_controllers.laws import inverse_dynamics_force
    from vdp_pidoc.checkpoint import shipped_checkpoint

    result = run(RunConfig(bag=str(tmp_path / 'bag'), controller='pidoc', mu=1.0, lam=5.0))
    assert result.ok, result.summary()
    record = read_run(tmp_path / 'bag')
    assert len(record.t) == 5001 and record.counts['/vdp/reference'] == 5001
    # The command is the inverse dynamics of the recorded network trajectory ...
    assert np.max(np.abs(record.force - inverse_dynamics_force(
        record.xp, record.vp, record.ap, 1.0))) <= 1e-12
    # ... and that trajectory is the shipped network evaluated at each stamp.
    net, _ = load(shipped_checkpoint(1.0, 5.0))
    x, v, a = with_derivatives(net, torch.tensor(record.t).reshape(-1, 1))
    assert np.allclose(record.xp, x.detach().numpy().ravel(), rtol=1e-9, atol=1e-10)
    assert np.allclose(record.ap, a.detach().numpy().ravel(), rtol=1e-9, atol=1e-10)
    assert record.run_info['controller']['checkpoint'].endswith('pidoc_mu1_lam5.pt')
