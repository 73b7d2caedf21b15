"""Run logs: a CSV of scalars and TensorBoard events, written by rank 0 only."""

from __future__ import annotations

import csv
from pathlib import Path

FIELDS = ("kind", "epoch", "step", "loss", "depth_loss", "seg_loss", "lr", "images_per_s",
          "rmse", "delta1", "people_iou", "mae", "absrel", "miou", "person_distance_rel")


def read_log(path: Path) -> list[dict[str, str]]:
    """The rows of a run's log.csv as dicts of strings ([] when the file does not exist)."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


class RunLogger:
    def __init__(self, out: Path, enabled: bool, resume_step: int | None = None):
        self.enabled = enabled
        self.path = Path(out) / "log.csv"
        self.writer = None
        if not enabled:
            return
        if resume_step is not None and self.path.exists():
            # drop rows a killed run wrote after its last checkpoint
            rows = [r for r in read_log(self.path) if int(r["step"]) <= resume_step]
            with open(self.path, "w", newline="") as f:
                writer = csv.DictWriter(f, FIELDS)
                writer.writeheader()
                writer.writerows(rows)
        elif not self.path.exists() or resume_step is None:
            with open(self.path, "w", newline="") as f:
                csv.DictWriter(f, FIELDS).writeheader()
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(Path(out) / "tensorboard"), purge_step=resume_step)

    def log(self, kind: str, epoch: int, step: int, values: dict) -> None:
        if not self.enabled:
            return
        row = {"kind": kind, "epoch": epoch, "step": step}
        row.update({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in values.items()
                    if k in FIELDS and v is not None})
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, FIELDS).writerow(row)
        for key, value in values.items():
            if isinstance(value, (int, float)) and value is not None:
                self.writer.add_scalar(f"{kind}/{key}", value, step)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
