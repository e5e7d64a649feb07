"""PIDOC: loss terms, derivatives, training, checkpoints; checked against independent
computations."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from vdp_pidoc import training
from vdp_pidoc.checkpoint import CheckpointError, load, save
from vdp_pidoc.inference import NumpyPidoc, ReferenceTrajectory
from vdp_pidoc.network import PidocNet, autograd_derivatives, with_derivatives
from vdp_pidoc.training import (
    TrainConfig,
    loss_terms,
    stop_reason,
    train,
    training_tensors,
    unforced_response,
)


def tiny_net():
    """One hidden layer of two tanh units with hand-set weights, on [0, 2]."""
    net = PidocNet(depth=1, width=2, t_span=(0.0, 2.0))
    with torch.no_grad():
        net.layers[0].weight.copy_(torch.tensor([[0.7], [-1.3]], dtype=torch.float64))
        net.layers[0].bias.copy_(torch.tensor([0.1, 0.4], dtype=torch.float64))
        net.layers[1].weight.copy_(torch.tensor([[1.5, 0.8]], dtype=torch.float64))
        net.layers[1].bias.copy_(torch.tensor([-0.2], dtype=torch.float64))
    return net


def tiny_by_hand(t):
    """x, x', x'' of tiny_net() written out: s = t - 1, h = tanh(w s + b)."""
    w, b, c, d = np.array([0.7, -1.3]), np.array([0.1, 0.4]), np.array([1.5, 0.8]), -0.2
    h = np.tanh(np.outer(t - 1.0, w) + b)
    x = h @ c + d
    v = ((1 - h ** 2) * w) @ c
    a = (-2 * h * (1 - h ** 2) * w ** 2) @ c
    return x, v, a


@pytest.mark.parametrize('reduction', ['mean', 'sum'])
@pytest.mark.parametrize('ic_target', ['desired', 'plant'])
def test_loss_terms_match_a_hand_computation(reduction, ic_target):
    t = np.array([0.0, 0.5, 1.0, 2.0])
    x_train = np.array([1.0, 0.8, 0.1, -1.2])
    lam = 3.0
    x, _, a = tiny_by_hand(t)
    reduce = np.mean if reduction == 'mean' else np.sum
    xd = lam * np.sin(t)
    want = {'mse_nn': reduce((x_train - x / lam) ** 2),
            'mse_i': (x[0] - (0.0 if ic_target == 'desired' else 1.0)) ** 2,
            'mse_d': reduce(((-xd - a) + (xd - x)) ** 2)}
    column = lambda a: torch.tensor(a, dtype=torch.float64).reshape(-1, 1)  # noqa: E731
    got = loss_terms(tiny_net(), column(t), column(x_train), lam, reduction, ic_target, x0=1.0)
    for key, value in want.items():
        assert float(got[key]) == pytest.approx(value, rel=1e-12, abs=1e-15)


def test_derivatives_match_autograd_and_finite_differences():
    """The forward propagation used for the loss against nested reverse-mode autograd and
    against central differences of the network's output."""
    torch.manual_seed(3)
    net = PidocNet()
    t = torch.linspace(0.5, 49.5, 25, dtype=torch.float64).reshape(-1, 1)
    x, v, a = with_derivatives(net, t)
    for mine, theirs in zip((x, v, a), autograd_derivatives(net, t)):
        assert torch.allclose(mine, theirs, rtol=1e-11, atol=1e-14)
    h = 1e-3
    with torch.no_grad():
        fd_v = (net(t + h) - net(t - h)) / (2 * h)
        fd_a = (net(t + h) - 2 * net(t) + net(t - h)) / h ** 2
    assert torch.allclose(v, fd_v, atol=1e-6, rtol=1e-5)
    assert torch.allclose(a, fd_a, atol=1e-5, rtol=1e-4)
    # and the loss's gradient in the weights is autograd's too
    grads = []
    for derivatives in (with_derivatives, autograd_derivatives):
        net.zero_grad()
        x, _, a = derivatives(net, t)
        ((a + x) ** 2).mean().backward()
        grads.append(torch.cat([p.grad.ravel() for p in net.parameters()]))
    assert torch.allclose(grads[0], grads[1], rtol=1e-9, atol=1e-13)


def test_numpy_inference_equals_autograd():
    torch.manual_seed(4)
    net = PidocNet()
    t = np.linspace(0.0, 50.0, 101)
    x, v, a = with_derivatives(net, torch.tensor(t).reshape(-1, 1))
    got = NumpyPidoc.of(net)(t)
    for mine, theirs in zip(got, (x, v, a)):
        assert np.allclose(mine, theirs.detach().numpy().ravel(), rtol=1e-10, atol=1e-12)
    reference = ReferenceTrajectory(NumpyPidoc.of(net), 0.5, 50.0)
    assert reference(12.5) == pytest.approx(tuple(c[0] for c in NumpyPidoc.of(net)(12.5)),
                                            abs=1e-13)
    assert reference(12.37) == pytest.approx(tuple(c[0] for c in NumpyPidoc.of(net)(12.37)),
                                             abs=1e-13)


# The paper's network on its 5001-step grid, evaluated as the node evaluates it, printed as
# a hash of the values' bytes.
GRID_VALUES = """
import hashlib, numpy as np, torch
from vdp_pidoc.inference import NumpyPidoc
from vdp_pidoc.network import PidocNet
torch.manual_seed(4)
values = NumpyPidoc.of(PidocNet())(np.arange(5001) * 0.01)
print(hashlib.sha256(b''.join(v.tobytes() for v in values)).hexdigest())
"""


def test_numpy_inference_gives_the_same_values_on_one_blas_thread_or_more():
    """OpenBLAS sums a product of 5001 rows one way on one thread and another on two
    (PIDOC's bags differed so); a run's processes may have either."""
    hashes = {threads: subprocess.run([sys.executable, '-c', GRID_VALUES], check=True,
                                      capture_output=True, text=True,
                                      env=dict(os.environ, OPENBLAS_NUM_THREADS=threads)
                                      ).stdout for threads in ('1', '2')}
    assert hashes['1'] == hashes['2'] and len(hashes['1']) == 65, hashes


def test_training_data_is_the_unforced_van_der_pol_response():
    t = np.linspace(0, 20, 201)
    x = unforced_response(1.0, t)
    assert x[0] == 1.0
    assert 1.9 < np.max(x[t > 10]) < 2.1  # the limit cycle of mu = 1 has amplitude ~2.01


SMALL = dict(mu=1.0, lam=2.0, t_end=5.0, dt=0.05, depth=2, width=8, seed=1)


def initial_terms(config):
    torch.manual_seed(config.seed)
    t, x_train = training_tensors(config)
    net = PidocNet(config.depth, config.width, (0.0, config.t_end),
                   dtype=getattr(torch, config.precision))
    return {k: float(v) for k, v in loss_terms(net, t, x_train, config.lam).items()}


def test_short_training_lowers_the_loss():
    config = TrainConfig(**SMALL, max_iter=60)
    before = initial_terms(config)
    result = train(config)
    after = result.metadata['final_loss']
    assert sum(after.values()) < 0.5 * sum(before.values())
    assert result.metadata['iterations'] > 0 and result.metadata['wall_s'] > 0


@pytest.mark.parametrize('term, weights', [('mse_nn', (1.0, 0.0, 0.0)),
                                           ('mse_i', (0.0, 1.0, 0.0)),
                                           ('mse_d', (0.0, 0.0, 1.0))])


def test_each_loss_term_alone_is_lowered_by_training(term, weights):
    """Each term trains on its own (the full loss trades them off: MSE_D can rise while the
    network grows to fit the data)."""
    config = TrainConfig(**SMALL, max_iter=30, weights=weights)
    before = initial_terms(config)[term]
    assert train(config).metadata['final_loss'][term] < 0.5 * before


def test_training_is_deterministic_for_a_seed():
    nets = [train(TrainConfig(**SMALL, max_iter=15)).net for _ in range(2)]
    for a, b in zip(nets[0].state_dict().values(), nets[1].state_dict().values()):
        assert torch.equal(a, b)


def test_training_in_chunks_follows_the_same_iterates(monkeypatch):
    """L-BFGS runs CHUNK iterations per step() call and its history carries over, so
    the chunks change nothing: the same weights as one long call."""
    nets = []
    for chunk in (40, 7):
        monkeypatch.setattr(training, 'CHUNK', chunk)
        result = train(TrainConfig(**SMALL, max_iter=40))
        assert result.metadata['iterations'] == 40 and result.metadata['stop'] == 'iteration cap'
        nets.append(result.net)
    for a, b in zip(nets[0].state_dict().values(), nets[1].state_dict().values()):
        assert torch.allclose(a, b, rtol=1e-9, atol=1e-12)
    history = result.metadata['history']
    assert [row[0] for row in history] == [7, 14, 21, 28, 35, 40]
    assert history[-1][1] < 0.9 * history[0][1]  # the chunks went on lowering the loss


def test_stop_rules():
    config = TrainConfig(mu=1.0, lam=5.0, max_iter=1000, plateau_window=200, plateau_rtol=0.01,
                         max_time_s=60.0)
    flat = [[100, 1.0, 1.0], [200, 0.999, 2.0], [300, 0.995, 3.0]]
    steep = [[100, 1.0, 1.0], [200, 0.9, 2.0], [300, 0.8, 3.0]]
    assert stop_reason(config, True, 300, 400, steep, 3.0) == 'converged (ftol/gtol)'
    assert stop_reason(config, False, 1000, 1100, steep, 3.0) == 'iteration cap'
    assert stop_reason(config, False, 300, 1250, steep, 3.0) == 'evaluation cap'
    assert stop_reason(config, False, 300, 400, flat, 3.0).startswith('converged (plateau')
    assert stop_reason(config, False, 300, 400, flat[1:], 3.0) is None  # too short: go on
    assert stop_reason(config, False, 300, 400, steep, 3.0) is None  # go on
    assert stop_reason(config, False, 300, 400, steep, 61.0) == 'time budget'


def test_compiled_loss_equals_the_plain_one():
    """--compile (used for the shipped networks) must not change the training."""
    config = TrainConfig(**SMALL, max_iter=3)
    plain = train(config).metadata['final_loss']
    compiled = train(TrainConfig(**SMALL, max_iter=3, compile=True)).metadata['final_loss']
    assert compiled == pytest.approx(plain, rel=1e-9)


def test_float32_training_as_the_reference_code(tmp_path):
    config = TrainConfig(**SMALL, max_iter=60, precision='float32')
    result = train(config)
    assert result.metadata['precision'] == 'float32'
    assert all(p.dtype == torch.float32 for p in result.net.parameters())
    assert sum(result.metadata['final_loss'].values()) < 0.7 * sum(initial_terms(config).values())
    save(tmp_path / 'f32.pt', result.net, result.metadata)  # loads as float64 for inference
    net, _ = load(tmp_path / 'f32.pt')
    t = torch.linspace(0, 5, 11, dtype=torch.float64).reshape(-1, 1)
    assert torch.allclose(net(t), result.net(t.float()).double(), atol=1e-5)


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    result = train(TrainConfig(**SMALL, max_iter=5))
    path = tmp_path / 'net.pt'
    save(path, result.net, result.metadata)
    net, meta = load(path, architecture=[1, 8, 8, 1])
    assert meta['case']['lam'] == 2.0 and meta['torch'] == torch.__version__
    t = torch.linspace(0, 5, 11, dtype=torch.float64).reshape(-1, 1)
    assert torch.equal(net(t), result.net(t))
    with pytest.raises(CheckpointError, match='checkpoint: no file at'):
        load(tmp_path / 'missing.pt')
    (tmp_path / 'corrupt.pt').write_bytes(b'\x80\x04 not a checkpoint')
    with pytest.raises(CheckpointError, match='is not a readable PIDOC checkpoint'):
        load(tmp_path / 'corrupt.pt')
    with pytest.raises(CheckpointError, match=r'holds a \[1, 8, 8, 1\] network, expected'):
        load(path, architecture=[1, 30, 30, 30, 30, 30, 30, 1])


def test_pidoc_info_tells_how_a_network_was_trained(tmp_path, capsys):
    from vdp_bringup.cli import main
    result = train(TrainConfig(**SMALL, max_iter=5))
    save(tmp_path / 'net.pt', result.net, result.metadata)
    assert main(['pidoc-info', str(tmp_path / 'net.pt')]) == 0
    line = capsys.readouterr().out.strip()
    meta = result.metadata
    assert line.startswith(f"{tmp_path / 'net.pt'}: mu=1 L=2 t=[0, 5] dt=0.05: 5 iterations")
    assert f"loss {sum(meta['final_loss'].values()):.5g}" in line
    assert line.endswith('stop: iteration cap')
    assert main(['pidoc-info']) == 0  # the shipped networks: one line each
    shipped = capsys.readouterr().out.splitlines()
    assert len(shipped) == 10 and all('iterations in' in row for row in shipped)
    assert main(['pidoc-info', str(tmp_path / 'missing.pt')]) == 2
    assert capsys.readouterr().err.strip() == \
        f"vdp pidoc-info: error: checkpoint: no file at {tmp_path / 'missing.pt'}"


def test_training_continues_from_a_checkpoint(tmp_path):
    first = train(TrainConfig(**SMALL, max_iter=10))
    save(tmp_path / 'a.pt', first.net, first.metadata)
    more = train(TrainConfig(**SMALL, max_iter=10), init=load(tmp_path / 'a.pt'))
    # It starts from the first sitting's best network and goes on lowering the loss.
    assert sum(more.metadata['final_loss'].values()) < sum(first.metadata['final_loss'].values())
    assert more.metadata['stop'] == 'iteration cap'
    assert more.metadata['iterations'] == first.metadata['iterations'] + 10
    assert more.metadata['continued_from'] == 1
    assert more.metadata['wall_s'] > first.metadata['wall_s']


def test_interrupted_training_saves_the_best_network_so_far(tmp_path):
    import subprocess
    from pathlib import Path

    from helpers import bar_count, wait_for
    out = tmp_path / 'net.pt'
    vdp = Path(__file__).resolve().parents[2] / 'scripts' / 'vdp'
    proc = subprocess.Popen([str(vdp), 'train-pidoc', '--mu', '1', '--lam', '5',
                             '--out', str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    count, stderr = bar_count(proc)
    wait_for(lambda: count() >= 1, timeout=120, proc=proc)  # its first line: iterations done
    proc.terminate()  # as Ctrl-C: the command line turns SIGTERM into KeyboardInterrupt
    proc.wait(timeout=60)
    stdout = proc.stdout.read()
    assert proc.returncode == 0, stderr()
    assert stdout.startswith('interrupted: ')
    net, meta = load(out)
    assert meta['stop'] == 'interrupted' and meta['iterations'] > 0
