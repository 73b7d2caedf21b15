"""benchmarks/depth_error_breakdown.py: the band around depth edges, and its dataset argument."""

import argparse

import numpy as np
import pytest
from conftest import load_script

breakdown = load_script("benchmarks/depth_error_breakdown.py")


@pytest.mark.parametrize("far_m, invalid_column, band_px, expected_columns", [
    (2.0, None, 1, []),            # a flat wall: no edge
    (2.04, None, 1, []),           # a 2 % step: within EDGE_JUMP
    (2.5, None, 1, [3, 4, 5, 6]),  # a 25 % step between columns 4 and 5, widened by 1
    (2.5, None, 2, [2, 3, 4, 5, 6, 7]),
    (2.5, 5, 1, []),               # the step's far side has no valid depth: no edge
])
def test_depth_edges(far_m, invalid_column, band_px, expected_columns):
    true_m = np.full((6, 10), 2.0)
    true_m[:, 5:] = far_m
    valid = np.ones(true_m.shape, bool)
    if invalid_column is not None:
        valid[:, invalid_column] = False
    edges = breakdown.depth_edges(true_m, valid, band_px)
    assert sorted(set(np.nonzero(edges)[1])) == expected_columns
    assert edges.any(axis=1).all() == bool(expected_columns)  # a vertical edge spans every row


def test_dataset_argument_names_the_missing_folder_and_split(tmp_path):
    with pytest.raises(argparse.ArgumentTypeError, match="not an hdes dataset"):
        breakdown.dataset_arg(str(tmp_path))
    (tmp_path / "index.jsonl").write_text("")
    (tmp_path / "splits").mkdir()
    with pytest.raises(argparse.ArgumentTypeError, match="missing split"):
        breakdown.dataset_arg(f"{tmp_path}:train")
    assert breakdown.dataset_arg(str(tmp_path)) == (tmp_path, None)
