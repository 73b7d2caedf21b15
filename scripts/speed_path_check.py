"""The speed-path release check of a training stage's candidate weights (scripts/check_stage.sh).

    python scripts/speed_path_check.py PERSON_STATISTIC.json [MODEL]

PERSON_STATISTIC.json: a `benchmarks/person_statistic.py --json` result (by default the 360 frames
of the development clips); MODEL: the weights' name there (default "shipped", which check_stage.sh
has just replaced with the candidate). `hdes run` measures people at the network's output size
(the speed path); the candidate passes if their median person distance error ("reported") is at
most MAX_WORSE_POINTS above that of the prediction upsampled to the frame first (the full path,
"frame size"). Until sitting 18 tests/test_run.py asserted this on the 3 people of two frames.
Exit status 0 when it passes, 1 when not; one line says why.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MAX_WORSE_POINTS = 1.0  # percentage points of median |relative error|, as tests/test_run.py allowed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("result", type=Path)
    parser.add_argument("model", nargs="?", default="shipped")
    args = parser.parse_args()
    try:
        statistics = json.loads(args.result.read_text())["statistics"]
        speed, full = (statistics[f"{args.model}: {name}"]["median_abs_rel"] for name in ("reported", "frame size"))
    except (OSError, ValueError, KeyError) as error:
        raise SystemExit(f"{args.result}: no person_statistic.py result for {args.model!r} ({error}); rerun "
                         f"benchmarks/person_statistic.py --json {args.result}")
    line = f"speed path {100 * speed:.2f} % against the full path's {100 * full:.2f} % (median person distance error)"
    if 100 * (speed - full) > MAX_WORSE_POINTS:
        raise SystemExit(f"speed-path check fails: {line}")
    print(f"speed-path check passes: {line}")


if __name__ == "__main__":
    main()
