"""Tracking and fused distances of `hdes run` on synthetic clips with exact ground truth (every
person's identity and distance in every frame): ID switches, missed / false person-frames, the
median distance error of each source, radial velocity and time-to-contact errors. Its per-source
robust sigmas are what `hdes.perception.geometry.SOURCE_REL_SIGMA` records.

    python benchmarks/tracking_fusion.py [--clips 20] [--frames 20] [--json docs/tracking_fusion.json]

Clips: the demo clip (`hdes demo`: approach scenario, seed 3, 60 frames) and --clips fresh
CAD-60-like clips (random scenario, seeds --first-seed onwards, never used for training), each run
through `hdes run` (JSON lines only) with the camera's intrinsics and mounting (height and pitch)
known, as a robot knows them. `--first-seed 9200 --no-demo` gives the calibration clips whose
"rel_sigma" is `hdes.perception.geometry.SOURCE_REL_SIGMA`; the reported clips start at 9100.
`--clips-dir runs/tracking_clips` keeps the rendered clips, so that a rerun with other weights or
settings only runs the pipeline.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from hdes.data.format import read_index, write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.data.synth.presets import get_preset
from hdes.deploy.benchmark import cpu_name
from hdes.deploy.predictor import Predictor
from hdes.perception.demo import write_clip_video
from hdes.perception.perceive import PerceptionConfig
from hdes.perception.pipeline import RunConfig, run
from hdes.perception.scoring import PeopleScore, score_people
from hdes.perception.tracking import TrackerConfig


def score_clip(config: SynthConfig, predictor: Predictor, clip: Path, out: Path, workers: int,
               tracker: TrackerConfig = TrackerConfig()) -> PeopleScore:
    """Renders `config` into `clip` (only the frames missing there) and runs it into `out`."""
    generate(config, clip, workers=workers, progress=False)
    truth = read_index(clip)
    perception = PerceptionConfig(intrinsics=truth[0].intrinsics.as_tuple(),
                                  camera_height_m=truth[0].extra["camera_height_m"],
                                  camera_pitch_deg=truth[0].extra["camera_pitch_deg"], tracker=tracker)
    out.mkdir(parents=True, exist_ok=True)
    run(str(write_clip_video(clip, out / "clip.mp4")), predictor,
        RunConfig(out=out / "run", perception=perception, draw=False))
    records = [json.loads(line) for line in (out / "run" / "people.jsonl").read_text().splitlines()]
    return score_people(records, truth, get_preset(config.preset).frame_dt_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clips", type=int, default=20)
    parser.add_argument("--frames", type=int, default=20, help="frames per fresh clip (default: %(default)s)")
    parser.add_argument("--model", help="default: the shipped weights")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2, help="rendering processes")
    parser.add_argument("--first-seed", type=int, default=9100, help="seed of the first fresh clip")
    parser.add_argument("--no-demo", action="store_true", help="fresh clips only")
    parser.add_argument("--accel", type=float, default=TrackerConfig.accel_mps2,
                        help="the tracker's process noise, m/s^2 (default: TrackerConfig's, %(default)s)")
    parser.add_argument("--note", default="", help="what else ran on the machine (kept in the JSON)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--clips-dir", type=Path,
                        help="keep the rendered clips here and reuse them on the next run (default: a temporary folder)")
    args = parser.parse_args()
    predictor = Predictor(args.model, threads=args.threads)
    sets = {} if args.no_demo else {"demo clip (approach, 60 frames)": [
        SynthConfig(preset="cad60", frames=60, seed=3, sequence_length=60, scenario="approach")]}
    sets[f"{args.clips} fresh CAD-60-like clips ({args.frames} frames each, seeds {args.first_seed}+)"] = [
        SynthConfig(preset="cad60", frames=args.frames, seed=args.first_seed + i, sequence_length=args.frames)
        for i in range(args.clips)]
    results = {"cpu": cpu_name(), "model": args.model or "shipped", "accel_mps2": args.accel, "note": args.note,
               "sets": {}}
    tracker = TrackerConfig(accel_mps2=args.accel)
    everything = PeopleScore()
    with tempfile.TemporaryDirectory() as tmp:
        for name, configs in sets.items():
            score = PeopleScore()
            for done, config in enumerate(configs, start=1):
                clip = f"{config.scenario}-{config.seed}-{config.frames}"
                score.add(score_clip(config, predictor, (args.clips_dir or Path(tmp)) / clip, Path(tmp) / clip,
                                     args.workers, tracker))
                # after every clip: a run stopped early keeps the clips scored so far
                results["sets"][name] = {"clips_scored": f"{done} of {len(configs)}", **score.summary()}
                print(json.dumps({name: results["sets"][name]}), flush=True)
                _write(args.json, results)
            everything.add(score)
    results["all"] = everything.summary()
    print(json.dumps({"all": results["all"]}), flush=True)
    _write(args.json, results)


def _write(path: Path | None, results: dict) -> None:
    if path is not None:
        write_text(path, json.dumps(results, indent=2) + "\n")

if __name__ == "__main__":
    main()
