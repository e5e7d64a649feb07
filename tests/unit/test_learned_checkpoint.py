"""The learned controllers' checkpoint file read without torch: every shipped checkpoint
gives torch.load's arrays and metadata, byte for byte; views, other globals and misfits;
and no controller node imports torch."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from vdp_controllers.learned_checkpoint import (
    CheckpointError,
    dense_layers,
    read_checkpoint,
    write_checkpoint,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(ROOT.glob('vdp_*/checkpoints/*.pt'))


def assert_same_state(mine: dict, theirs: dict):
    assert list(mine) == list(theirs)
    for key, tensor in theirs.items():
        want = tensor.numpy()
        assert isinstance(mine[key], np.ndarray), key
        assert (mine[key].dtype, mine[key].shape) == (want.dtype, want.shape), key
        assert mine[key].tobytes() == want.tobytes(), key


@pytest.mark.parametrize('path', SHIPPED, ids=[path.name for path in SHIPPED])
def test_a_shipped_checkpoint_reads_as_torch_loads_it(path):
    theirs = torch.load(path, map_location='cpu', weights_only=True)
    state, metadata = read_checkpoint(path, theirs['format'], 'learned')
    assert_same_state(state, theirs['state_dict'])
    assert json.dumps(metadata) == json.dumps(theirs['metadata'])  # NaNs compare so


def test_the_shipped_checkpoints_are_all_there():
    assert len(SHIPPED) == 22  # 10 PIDOC, 10 per-case DPC, the conditioned DPC, the RL


def test_views_offsets_and_both_float_widths_read_as_torch_loads_them(tmp_path):
    """A tensor that is a view of a larger storage (an offset, strides) is rebuilt from it."""
    base = torch.arange(60, dtype=torch.float64).reshape(6, 10)
    state = {'t': base.T[2:5], 'row': base[3, 1::3], 'f32': torch.randn(4, 3),
             'scalar': torch.tensor(2.5)}
    torch.save({'format': 'test/1', 'state_dict': state, 'metadata': {'a': [1, 'b']}},
               tmp_path / 'views.pt')
    mine, metadata = read_checkpoint(tmp_path / 'views.pt', 'test/1', 'test')
    assert metadata == {'a': [1, 'b']}
    for key, tensor in state.items():
        assert mine[key].dtype == tensor.numpy().dtype
        assert np.array_equal(mine[key], tensor.numpy()), key


def test_a_checkpoint_naming_any_other_global_is_refused_unread(tmp_path):
    torch.save({'format': 'test/1', 'state_dict': {}, 'metadata': {'p': Path('/x')}},
               tmp_path / 'other.pt')
    with pytest.raises(CheckpointError, match=r'other.pt is not a readable test checkpoint$'):
        read_checkpoint(tmp_path / 'other.pt', 'test/1', 'test')


def test_dense_layers_say_which_key_does_not_fit(tmp_path):
    module = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Linear(4, 1))
    write_checkpoint(tmp_path / 'm.pt', 'test/1', module, {})
    state, _ = read_checkpoint(tmp_path / 'm.pt', 'test/1', 'test')
    layers = dense_layers(tmp_path / 'm.pt', state, ['0', '1'], [3, 4, 1])
    for (w, b), layer in zip(layers, module):
        assert w.dtype == np.float64 and np.array_equal(w, layer.weight.detach().double())
        assert np.array_equal(b, layer.bias.detach().double())
    with pytest.raises(CheckpointError, match=r'does not fit its architecture \[3, 5, 1\]: '
                                              r'0.weight$'):
        dense_layers(tmp_path / 'm.pt', state, ['0', '1'], [3, 5, 1])
    with pytest.raises(CheckpointError, match=r'does not fit its architecture \[3, 4, 1\]: '
                                              r'1.bias$'):
        dense_layers(tmp_path / 'm.pt', state, ['0', 'out'], [3, 4, 1])


def test_no_controller_node_imports_torch():
    """A PIDOC node's start took 1.60 s of CPU with torch, 0.38 s without."""
    done = subprocess.run([sys.executable, '-c', (
        'import sys, vdp_pidoc.pidoc_node, vdp_dpc.dpc_node, vdp_rl.rl_node, '
        'vdp_bringup.cli; print(sorted(m for m in sys.modules if m.split(".")[0] == "torch"))'
    )], capture_output=True, text=True, check=True, timeout=120)
    assert done.stdout.strip() == '[]'
