"""`hdes demo`: a synthetic clip of people walking toward and past the camera, run through
`hdes run` with the shipped weights, scored against the clip's exact ground truth."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..data.format import frame_paths, read_index, read_rgb, write_png
from ..data.synth.generator import SynthConfig, generate
from ..deploy.predictor import Predictor, default_model_path
from ..visualize import grid
from .pipeline import RunConfig, RunSummary, run


@dataclass(frozen=True)
class DistanceScore:
    matched: int  # predicted people matched to a ground-truth person
    missed: int  # ground-truth people with no match
    median_abs_m: float | None
    median_rel: float | None


def _iou(a, b) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union else 0.0


def score_distances(people_jsonl: Path, clip: Path, min_iou: float = 0.3) -> DistanceScore:
    """Match each frame's predicted people to ground truth by box IoU (greedy) and compare distances."""
    truth = {i: r for i, r in enumerate(read_index(clip))}
    errors, missed = [], 0
    for line in Path(people_jsonl).read_text().splitlines():
        record = json.loads(line)
        gt = list(truth[record["frame"]].people or [])
        predicted = sorted(record["people"], key=lambda p: -p["pixels"])
        for person in gt:
            best = max(predicted, key=lambda p: _iou(p["bbox"], person.bbox), default=None)
            if best is None or _iou(best["bbox"], person.bbox) < min_iou:
                missed += 1
                continue
            predicted.remove(best)
            errors.append((abs(best["distance_m"] - person.distance_m), person.distance_m))
    if not errors:
        return DistanceScore(0, missed, None, None)
    abs_err = np.array([e for e, _ in errors])
    rel = abs_err / np.array([d for _, d in errors])
    return DistanceScore(len(errors), missed, float(np.median(abs_err)), float(np.median(rel)))


def write_clip_video(clip: Path, out: Path, fps: float = 10.0) -> Path:
    records = read_index(clip)
    first = read_rgb(frame_paths(clip, records[0].frame)["rgb"])
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (first.shape[1], first.shape[0]))
    for record in records:
        writer.write(cv2.cvtColor(read_rgb(frame_paths(clip, record.frame)["rgb"]), cv2.COLOR_RGB2BGR))
    writer.release()
    return out


def contact_sheet_from_video(video: Path, out: Path, count: int = 6) -> Path:
    capture = cv2.VideoCapture(str(video))
    frames = []
    while True:
        ok, bgr = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    capture.release()
    if not frames:
        raise ValueError(f"{video}: no frames to put on a sheet")
    picks = [frames[i] for i in np.linspace(0, len(frames) - 1, min(count, len(frames))).round().astype(int)]
    write_png(out, grid([picks[i:i + 2] for i in range(0, len(picks), 2)]))
    return out


def demo(out: Path = Path("demo_out"), *, frames: int = 60, seed: int = 3, model: str | None = None,
         backend: str = "torch", warn_distance_m: float = 2.0) -> tuple[RunSummary, DistanceScore]:
    out = Path(out)
    clip = out / "clip"
    generate(SynthConfig(preset="cad60", frames=frames, seed=seed, sequence_length=frames, scenario="approach"),
             clip, progress=False)
    video = write_clip_video(clip, out / "clip.mp4")
    predictor = Predictor(model or default_model_path(), backend=backend)
    summary = run(str(video), predictor, RunConfig(out=out, warn_distance_m=warn_distance_m))
    sheet = contact_sheet_from_video(out / "annotated.mp4", out / "sheet.png")
    summary.outputs.append(str(sheet))
    return summary, score_distances(out / "people.jsonl", clip)
