"""The tracking release check of a training stage's candidate weights (scripts/check_stage.sh).

    python scripts/tracking_check.py CANDIDATE.json COMMITTED.json

Both files are `benchmarks/tracking_fusion.py --json` results of one set of clips, the candidate's
and the committed weights' (check_stage.sh runs the development clips: approach scenario, seeds
9300+, each with its own fusion calibration). The candidate passes if
1. its ID switches are at most MAX_ID_SWITCHES_PER_100 per 100 person-frames (the tracking target),
   or no more than the committed weights';
2. its fused + smoothed median person distance error is at most MAX_WORSE_POINTS above theirs.
Exit status 0 when it passes, 1 when not; one line says why. Added in sitting 18, after stage 17
passed the selection sets and the release tests but switched IDs three times as often on these clips.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAX_ID_SWITCHES_PER_100 = 1.0
MAX_WORSE_POINTS = 0.1  # percentage points of median |relative error|


def summary(path: Path) -> dict:
    """The pooled results ("all") of a tracking_fusion.py JSON file."""
    try:
        return json.loads(path.read_text())["all"]
    except (OSError, ValueError, KeyError) as error:
        raise SystemExit(f"{path}: not a finished benchmarks/tracking_fusion.py result ({error}); rerun it")


def reasons_to_hold_back(candidate: dict, committed: dict) -> list[str]:
    """What fails the check (empty when the candidate passes)."""
    reasons = []
    switches, theirs = candidate["id_switches_per_100"], committed["id_switches_per_100"]
    if switches > max(MAX_ID_SWITCHES_PER_100, theirs):
        reasons.append(f"{switches} ID switches per 100 person-frames (committed {theirs}, target <= {MAX_ID_SWITCHES_PER_100:g})")
    error, their_error = (r["median_abs_rel"]["fused_smoothed"] for r in (candidate, committed))
    if 100 * (error - their_error) > MAX_WORSE_POINTS:
        reasons.append(f"fused + smoothed distance error {100 * error:.2f} % against {100 * their_error:.2f} %")
    return reasons


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("candidate", type=Path)
    parser.add_argument("committed", type=Path)
    args = parser.parse_args()
    reasons = reasons_to_hold_back(summary(args.candidate), summary(args.committed))
    if reasons:
        raise SystemExit("tracking check fails: " + "; ".join(reasons))
    print("tracking check passes")


if __name__ == "__main__":
    main()
