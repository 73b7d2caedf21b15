"""`hdes demo`: a synthetic clip of people walking toward and past the camera, run through
`hdes run` with the shipped weights, scored against the clip's exact ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from ..data.format import frame_paths, read_index, read_rgb, write_png
from ..data.synth.generator import SynthConfig, generate
from ..data.synth.presets import get_preset
from ..deploy.predictor import Predictor, default_model_path
from ..visualize import grid
from .perceive import PerceptionConfig
from .pipeline import RunConfig, RunSummary, run
from .scoring import PeopleScore, score_people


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


def approach_warnings(people_jsonl: Path) -> list[str]:
    """One line each time a track's warning comes on in `hdes run`'s people.jsonl: who, where, how
    fast and how soon (time to contact) when approaching, else how near."""
    lines, warned = [], set()
    for line in Path(people_jsonl).read_text().splitlines():
        record = json.loads(line)
        for person in record["people"]:
            key = person["track_id"] if person["track_id"] is not None else (record["frame"], person["id"])
            if not person["too_close"]:
                warned.discard(key)
                continue
            if key in warned:
                continue
            warned.add(key)
            who = f"person #{person['track_id']}" if person["track_id"] is not None else f"person {person['id']}"
            what = (f"approaching at {-person['radial_velocity_mps']:.1f} m/s, contact in "
                    f"{person['time_to_contact_s']:.1f} s" if person["time_to_contact_s"] is not None
                    else f"nearest point {person['nearest_m']:.2f} m")
            lines.append(f"frame {record['frame']} ({record['timestamp_s']:.1f} s): WARNING {who} at "
                         f"{person['distance_m']:.2f} m, {what}")
    return lines


def demo(out: Path = Path("demo_out"), *, frames: int = 60, seed: int = 3, model: str | None = None,
         backend: str | None = None, warn_distance_m: float = 2.0, warn_ttc_s: float = 3.0
         ) -> tuple[RunSummary, PeopleScore]:
    """Render the clip, run it through `hdes run` (the camera's mounting, height and pitch, and its
    intrinsics known, as on a robot) and score the people against the clip's ground truth."""
    out = Path(out)
    clip = out / "clip"
    config = SynthConfig(preset="cad60", frames=frames, seed=seed, sequence_length=frames, scenario="approach")
    generate(config, clip, progress=False)
    video = write_clip_video(clip, out / "clip.mp4")
    truth = read_index(clip)
    predictor = Predictor(model or default_model_path(), backend=backend)
    perception = PerceptionConfig(intrinsics=truth[0].intrinsics.as_tuple(),
                                  camera_height_m=truth[0].extra["camera_height_m"],
                                  camera_pitch_deg=truth[0].extra["camera_pitch_deg"],
                                  warn_distance_m=warn_distance_m, warn_ttc_s=warn_ttc_s)
    for earlier in (out / "people.jsonl", out / "annotated.mp4"):  # the demo replaces its own outputs
        earlier.unlink(missing_ok=True)
    summary = run(str(video), predictor, RunConfig(out=out, perception=perception))
    sheet = contact_sheet_from_video(out / "annotated.mp4", out / "sheet.png")
    summary.outputs.append(str(sheet))
    records = [json.loads(line) for line in (out / "people.jsonl").read_text().splitlines()]
    return summary, score_people(records, truth, get_preset(config.preset).frame_dt_s)
