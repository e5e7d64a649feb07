"""The paper's sweep of FF, FB and C computed directly hashes as its bags did before the
registries (tests/paper_hashes.py): stamps, states and commands unchanged, bit for bit."""

import pytest
from paper_hashes import HASHES, loop_hash

from vdp_bringup.study import paper_cases, run_name
from vdp_controllers.laws import make_control_law, resolve_gains
from vdp_plant.closed_loop import simulate
from vdp_plant.timebase import time_grid


@pytest.mark.parametrize('controller', ['ff', 'fb', 'c'])
def test_the_papers_cases_computed_directly_hash_as_their_bags_did(controller):
    grid = time_grid(0.01, 50.0)
    for case in paper_cases():
        gains = resolve_gains('cooper2017', case.mu) if controller != 'ff' else None
        traj = simulate(make_control_law(controller, case.lam, case.mu, gains), grid, case.mu)
        stamps = [grid.stamp_ns(k) for k in range(grid.n_steps + 1)]
        name = run_name(controller, case)
        assert loop_hash(stamps, traj.x, traj.v, traj.force) == HASHES[name], name
