"""The checkpoint file of the project's learned controllers (PIDOC, DPC, and a user's own):
{'format', 'state_dict', 'metadata'}, written by torch.save and plain enough for
torch.load(weights_only=True), with one-line errors.  It is read here without torch, into
numpy arrays: a controller node then needs no torch (a PIDOC node's start took 1.60 s of
CPU with it, 0.38 s without: `scripts/bench --only starts`).  It sits below the learned
packages, so that neither imports the other."""

import collections
import io
import json
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdp_plant.errors import ParameterError


class CheckpointError(ParameterError):
    """A checkpoint that is missing, unreadable or for something else."""


@dataclass(frozen=True)
class TrainingSummary:
    """How a learned feedback policy was trained, for the report's training table: what
    it cost and the error its training reached, each saying what it counts."""

    samples: int
    samples_are: str  # 'environment steps', 'rollout steps through the model'
    wall_s: float
    cpu_s: float
    error: float
    error_is: str  # its definition, with its units


def shipped_folder(package: str) -> Path:
    """The folder of the checkpoints installed with `package` (share/PACKAGE/checkpoints)."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory(package), 'checkpoints')


def write_checkpoint(path: str | Path, fmt: str, module, metadata: dict) -> None:
    """Write `module`'s state (a torch module) and `metadata` as a `fmt` checkpoint."""
    import torch  # lazy: only the learned controllers need it
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().clone() for k, v in module.state_dict().items()}
    plain = json.loads(json.dumps(metadata, default=str))  # loadable with weights_only
    torch.save({'format': fmt, 'state_dict': state, 'metadata': plain}, path)


# torch.save's file is a zip: FOLDER/data.pkl pickles the object, each tensor's storage
# a persistent id whose bytes are FOLDER/data/KEY, little-endian.  These are the only
# globals a state dict's pickle names: anything else is refused, as weights_only does.
STORAGE_DTYPES = {'DoubleStorage': np.float64, 'FloatStorage': np.float32}


def rebuild_array(storage, offset, size, stride, *_):
    """The array torch._utils._rebuild_tensor_v2 would make a tensor of (offset and strides
    in elements)."""
    item = storage.itemsize
    return np.lib.stride_tricks.as_strided(storage[offset:], tuple(size),
                                           tuple(step * item for step in stride)).copy()


class StateUnpickler(pickle.Unpickler):
    """A torch.save checkpoint's object, its tensors as numpy arrays."""

    def __init__(self, archive: zipfile.ZipFile):
        pickled = next(name for name in archive.namelist() if name.endswith('/data.pkl'))
        self.archive, self.folder = archive, pickled.rsplit('/', 1)[0]
        if archive.read(f'{self.folder}/byteorder') != b'little':
            raise pickle.UnpicklingError('not little-endian')
        super().__init__(io.BytesIO(archive.read(pickled)))

    def find_class(self, module, name):
        if (module, name) == ('collections', 'OrderedDict'):
            return collections.OrderedDict
        if (module, name) == ('torch._utils', '_rebuild_tensor_v2'):
            return rebuild_array
        if module == 'torch' and name in STORAGE_DTYPES:
            return np.dtype(STORAGE_DTYPES[name]).newbyteorder('<')
        raise pickle.UnpicklingError(f'{module}.{name} is not allowed')

    def persistent_load(self, pid):
        _, dtype, key, _, count = pid  # ('storage', its type, key, location, elements)
        return np.frombuffer(self.archive.read(f'{self.folder}/data/{key}'), dtype, count)


def read_checkpoint(path: str | Path, fmt: str, what: str) -> tuple[dict, dict]:
    """(state dict of numpy arrays, metadata) of the `fmt` checkpoint at `path`, without
    torch; CheckpointError with a one-line reason otherwise (`what` names the kind:
    'PIDOC')."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'checkpoint: no file at {path}')
    try:
        with zipfile.ZipFile(path) as archive:
            data = StateUnpickler(archive).load()
    except Exception:  # noqa: BLE001 - every way of being unreadable gives the same answer
        raise CheckpointError(f'checkpoint: {path} is not a readable {what} checkpoint') \
            from None
    if not isinstance(data, dict) or data.get('format') != fmt:
        raise CheckpointError(f'checkpoint: {path} is not a {fmt} checkpoint')
    return data['state_dict'], data['metadata']


def dense_layers(path: str | Path, state: dict, names: list[str], sizes: list[int],
                 others: tuple[str, ...] = ()) -> list:
    """The (weight, bias) float64 arrays of the dense layers `names` (state keys
    NAME.weight, NAME.bias) of sizes[i] -> sizes[i + 1] inputs and outputs, as torch's
    Linear holds them; CheckpointError where the state does not fit (a key missing, of
    another shape, or neither theirs nor among `others`)."""
    shapes = {f'{name}.{part}': shape for name, inputs, outputs in zip(names, sizes, sizes[1:])
              for part, shape in (('weight', (outputs, inputs)), ('bias', (outputs,)))}
    misfit = sorted(set(shapes) ^ (set(state) - set(others))) or \
        [key for key, shape in shapes.items() if np.shape(state[key]) != shape]
    if misfit:
        raise CheckpointError(f'checkpoint: {path} does not fit its architecture {sizes}: '
                              f'{misfit[0]}')
    return [(np.asarray(state[f'{name}.weight'], np.float64),
             np.asarray(state[f'{name}.bias'], np.float64)) for name in names]


def listed_layers(path: str | Path, state: dict, architecture: list[int],
                  others: tuple[str, ...] = ()) -> list:
    """dense_layers of a torch ModuleList named `layers` (layers.I.weight, layers.I.bias),
    as PIDOC's network and DPC's policies hold theirs."""
    names = [f'layers.{i}' for i in range(len(architecture) - 1)]
    return dense_layers(path, state, names, architecture, others)


def numpy_layers(pairs) -> list:
    """(weight, bias) torch tensors as numpy arrays of their own: a torch module's numpy
    twin, for tests and training's evaluations (no torch import needed here)."""
    return [(w.detach().numpy().copy(), b.detach().numpy().copy()) for w, b in pairs]


def load_state(path: str | Path, module, state: dict) -> None:
    """Load `state` (numpy arrays) into `module`, a torch module; CheckpointError where it
    does not fit."""
    import torch  # lazy: only training and the torch modules need it
    try:
        module.load_state_dict({key: torch.from_numpy(value) for key, value in state.items()})
    except (RuntimeError, KeyError) as error:
        raise CheckpointError(f'checkpoint: {path} does not fit its architecture: '
                              f'{str(error).splitlines()[0]}') from None


def print_descriptions(paths: list, folder: Path, load_metadata, describe) -> int:
    """`vdp *-info`: a line on each checkpoint at `paths` (default: those in `folder`)."""
    for path in paths or sorted(folder.glob('*.pt')):
        print(f'{path}: {describe(load_metadata(path))}')
    return 0


def outside_region(mu: float, lam: float, case: dict) -> str:
    """Why (mu, L) is outside the region a conditioned policy was trained on (`case`, its
    checkpoint's: mu_range, lam_range, stiffness), or '' where it is inside."""
    (mu_low, mu_high), (lam_low, lam_high) = case['mu_range'], case['lam_range']
    if mu_low <= mu <= mu_high and lam_low <= lam <= lam_high and \
            mu * (lam ** 2 - 1.0) <= case['stiffness']:
        return ''
    return (f'mu={mu:g}, L={lam:g} is outside the region the policy was trained on '
            f'(mu in {mu_low:g}..{mu_high:g}, L in {lam_low:g}..{lam_high:g}, '
            f"mu (L^2 - 1) <= {case['stiffness']:g})")


def check_trained_step(path, metadata: dict, dt: float) -> None:
    """Refuse a policy trained with another loop step than the run's: it learned the force
    held over its own."""
    trained = metadata['case']['dt']
    if trained != dt:
        raise CheckpointError(f'checkpoint: {path} was trained for dt={trained:g}, not '
                              f'dt={dt:g}')
