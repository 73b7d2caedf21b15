"""The learning curve of a run: validation metrics against training samples seen.

    python scripts/learning_curve.py runs/v2-hdesnet --out docs/learning_curve.png

Reads RUN/log.csv (validation rows) and RUN/config.json (batch size); draws RMSE, People IoU
and the median relative person distance error, and prints them as a markdown table.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hdes.engine.logger import read_log

METRICS = (("rmse", "RMSE (m)", 1.0), ("people_iou", "People IoU (%)", 100.0),
           ("person_distance_rel", "person distance error, median (%)", 100.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path, default=Path("docs/learning_curve.png"))
    args = parser.parse_args()
    batch = json.loads((args.run / "config.json").read_text())["recipe"]["batch_size"]
    rows = [r for r in read_log(args.run / "log.csv") if r["kind"] == "val"]
    if not rows:
        raise SystemExit(f"{args.run / 'log.csv'}: no validation rows yet")
    samples = [int(r["step"]) * batch for r in rows]
    print("| samples seen | " + " | ".join(label for _, label, _ in METRICS) + " |")
    print("|---|" + "---|" * len(METRICS))
    for n, r in zip(samples, rows):
        print(f"| {n} | " + " | ".join(f"{float(r[k]) * s:.3g}" for k, _, s in METRICS) + " |")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.ticker
    except ImportError:
        raise SystemExit("no picture: matplotlib is not installed (pip install matplotlib)") from None
    figure, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.2))
    for axis, (key, label, scale) in zip(axes, METRICS):
        axis.plot(samples, [float(r[key]) * scale for r in rows], marker="o")
        axis.set_xlabel("training samples seen (thousands)")
        axis.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:g}"))
        axis.set_title(label, fontsize=10)
        axis.grid(alpha=0.3)
    figure.suptitle(f"{args.run.name}: validation ({rows[-1]['step']} steps of batch {batch})", fontsize=10)
    figure.tight_layout()
    figure.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
