"""benchmarks/resolution_cap.py: the truth through a coarser grid, with holes left out of the average."""

import numpy as np
from conftest import load_script

resolution_cap = load_script("benchmarks/resolution_cap.py")


def test_holes_do_not_pull_the_cells_average_down():
    depth = np.full((8, 8), 2.0, np.float32)
    depth[::3, ::2] = 0.0  # holes
    back = resolution_cap.through_grid(depth, (depth > 0).astype(np.float32), 4)
    assert np.allclose(back, 2.0, atol=1e-5)


def test_an_edge_is_blurred_by_the_grid_and_kept_at_stride_1():
    depth = np.full((8, 8), 1.0, np.float32)
    depth[:, 3:] = 5.0  # an edge inside a stride-4 cell
    ones = np.ones_like(depth)
    assert np.allclose(resolution_cap.through_grid(depth, ones, 1), depth)
    coarse = resolution_cap.through_grid(depth, ones, 4)
    assert np.abs(coarse - depth).max() > 1.0
