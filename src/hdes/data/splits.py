"""Train/test splits: 9:1 by sequence (default, leak-free) or by frame (the paper), seeded."""

from __future__ import annotations

import hashlib
from pathlib import Path

from .format import FrameRecord, completed_records, write_index, write_text

SPLIT_BY = ("sequence", "frame")


def _rank(key: str, seed: int) -> str:
    return hashlib.sha256(f"{seed}:{key}".encode()).hexdigest()


def make_splits(records: list[FrameRecord], *, by: str = "sequence", test_share: float = 0.1,
                seed: int = 0) -> dict[str, list[str]]:
    """Assign every frame to train or test; the same inputs always give the same split.

    Groups (sequences or frames) are ordered by a seeded hash and the first
    round(test_share · groups) go to test, at least one when there are two or more groups.
    """
    if by not in SPLIT_BY:
        raise ValueError(f"split by {by!r}; choose one of: {', '.join(SPLIT_BY)}")
    key = (lambda r: r.sequence) if by == "sequence" else (lambda r: r.frame)
    groups = sorted({key(r) for r in records}, key=lambda g: _rank(g, seed))
    n_test = round(test_share * len(groups))
    if len(groups) >= 2:
        n_test = min(max(n_test, 1), len(groups) - 1)
    test_groups = set(groups[:n_test])
    frames = sorted(records, key=lambda r: r.frame)
    return {"train": [r.frame for r in frames if key(r) not in test_groups],
            "test": [r.frame for r in frames if key(r) in test_groups]}


def finalize(root: Path, *, by: str = "sequence", test_share: float = 0.1, seed: int = 0) -> list[FrameRecord]:
    """Write index.jsonl and splits/ from the completed frames under `root`."""
    records = completed_records(root)
    write_index(root, records)
    for split, frames in make_splits(records, by=by, test_share=test_share, seed=seed).items():
        write_text(Path(root) / "splits" / f"{split}.txt", "".join(f + "\n" for f in frames))
    return records
