"""Tracking and fused distances of `hdes run` on synthetic clips with exact ground truth (every
person's identity and distance in every frame): ID switches, missed / false person-frames, the
median distance error of each source, radial velocity and time-to-contact errors. Its per-source
robust spreads and biases, measured with --calibrate, become the weights' fusion calibration.

    python benchmarks/tracking_fusion.py [--clips 20] [--frames 20] [--json docs/tracking_fusion.json]

Clips: the demo clip (`hdes demo`: approach scenario, seed 3, 60 frames) and --clips fresh
CAD-60-like clips (random scenario, seeds --first-seed onwards, never used for training), each run
through `hdes run` (JSON lines only) with the camera's intrinsics and mounting (height and pitch)
known, as a robot knows them (`--pitch-unknown`: the height only). `--calibrate` measures on the
calibration clips (seeds 9200+, no demo clip) and stores each source's "rel_sigma" and "median_rel_bias" in the weights,
and its bias over the person-frames cut by the bottom edge where it has at least 30 of them
(`hdes.perception.geometry.FusionCalibration`); the reported clips start at 9100. The development
clips, for choosing settings: `--clips 6 --frames 60 --scenario approach --first-seed 9300 --no-demo`.
`--clips-dir runs/tracking_clips` keeps the rendered clips, so that a rerun with other weights or
settings only runs the pipeline. `--body-heights who` runs the clips' twins with WHO-calibrated
people (the same scenes and paths; `hdes data synth --body-heights`), kept in folders named ...-who.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from hdes.data.format import read_index, write_text
from hdes.data.synth.generator import SCENARIOS, SynthConfig, generate
from hdes.data.synth.presets import BODY_HEIGHTS, get_preset
from hdes.deploy.benchmark import cpu_name
from hdes.deploy.predictor import Predictor, default_model_path
from hdes.engine.checkpoint import write_fusion_calibration
from hdes.perception.demo import write_clip_video
from hdes.perception.geometry import DISTANCE_SOURCES, FusionCalibration
from hdes.perception.perceive import PerceptionConfig
from hdes.perception.pipeline import RunConfig, run
from hdes.perception.scoring import PeopleScore, score_people
from hdes.perception.tracking import TrackerConfig

REPORT_SEED, CALIBRATION_SEED = 9100, 9200  # first seeds of the reported and the calibration clips
CUT_BIAS_MIN_FRAMES = 30  # person-frames cut by the bottom edge a source needs for a bias of its own there


def score_clip(config: SynthConfig, predictor: Predictor, clip: Path, out: Path, workers: int,
               tracker: TrackerConfig = TrackerConfig(), pitch_known: bool = True,
               fuse_sources: tuple[str, ...] = PerceptionConfig.fuse_sources) -> PeopleScore:
    """Renders `config` into `clip` (only the frames missing there) and runs it into `out`; the camera's
    pitch is given, or fitted from the predicted depth (pitch_known False); fuse_sources as `hdes run --fuse`."""
    generate(config, clip, workers=workers, progress=False)
    truth = read_index(clip)
    perception = PerceptionConfig(intrinsics=truth[0].intrinsics.as_tuple(),
                                  camera_height_m=truth[0].extra["camera_height_m"],
                                  camera_pitch_deg=truth[0].extra["camera_pitch_deg"] if pitch_known else None,
                                  tracker=tracker, fuse_sources=fuse_sources)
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
    parser.add_argument("--first-seed", type=int, help=f"seed of the first fresh clip (default: {REPORT_SEED}; "
                                                            f"{CALIBRATION_SEED} with --calibrate)")
    parser.add_argument("--scenario", default="random", choices=SCENARIOS, help="of the fresh clips (default: %(default)s; the "
                                                              "development clips: approach, seeds 9300+)")
    parser.add_argument("--no-demo", action="store_true", help="fresh clips only")
    parser.add_argument("--body-heights", default="uniform", choices=BODY_HEIGHTS,
                        help="how the people's ages and heights are drawn (hdes data synth --body-heights; "
                             "default: %(default)s)")
    parser.add_argument("--calibrate", action="store_true",
                        help=f"store each source's measured spread and bias in the weights (--model: a .safetensors "
                             f"file, default the shipped weights) as their fusion calibration; measured on the "
                             f"calibration clips (seeds {CALIBRATION_SEED}+, no demo clip)")
    parser.add_argument("--accel", type=float, default=TrackerConfig.accel_mps2,
                        help="the tracker's process noise, m/s^2 (default: TrackerConfig's, %(default)s)")
    parser.add_argument("--fuse", default=",".join(PerceptionConfig.fuse_sources), metavar="SOURCES",
                        help="the distance sources fused, as `hdes run --fuse` (default: %(default)s)")
    parser.add_argument("--pitch-unknown", action="store_true",
                        help="give the camera's height only: its pitch is fitted from the predicted depth")
    parser.add_argument("--input-size", metavar="HxW", help="the network's input, as `hdes run --input-size` "
                                                            "(default: the model's)")
    parser.add_argument("--flip-average", action="store_true", help="average each frame with its mirror image, "
                                                                    "as `hdes run --flip-average`")
    parser.add_argument("--note", default="", help="what else ran on the machine (kept in the JSON)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--clips-dir", type=Path,
                        help="keep the rendered clips here and reuse them on the next run (default: a temporary folder)")
    args = parser.parse_args()
    if args.calibrate and (args.first_seed not in (None, CALIBRATION_SEED) or args.scenario != "random"
                           or args.pitch_unknown or args.input_size or args.flip_average):
        parser.error(f"--calibrate measures on the calibration clips only (random scenario, seeds {CALIBRATION_SEED}+, "
                     f"the mounting known, the model's input size, one pass)")
    if args.calibrate:
        args.first_seed, args.no_demo = CALIBRATION_SEED, True
    input_hw = tuple(int(v) for v in args.input_size.split("x")) if args.input_size else None
    fuse_sources = tuple(args.fuse.split(","))
    args.first_seed = REPORT_SEED if args.first_seed is None else args.first_seed
    weights = Path(args.model) if args.model else default_model_path()
    if args.calibrate and weights.suffix != ".safetensors":
        parser.error(f"--calibrate writes into .safetensors weights, not {weights}")
    predictor = Predictor(weights, threads=args.threads, input_hw=input_hw, flip_average=args.flip_average)
    sets = {} if args.no_demo else {"demo clip (approach, 60 frames)": [
        SynthConfig(preset="cad60", frames=60, seed=3, sequence_length=60, scenario="approach",
                    body_heights=args.body_heights)]}
    sets[f"{args.clips} fresh CAD-60-like clips ({args.scenario}, {args.frames} frames each, seeds {args.first_seed}+)"] = [
        SynthConfig(preset="cad60", frames=args.frames, seed=args.first_seed + i, sequence_length=args.frames,
                    scenario=args.scenario, body_heights=args.body_heights) for i in range(args.clips)]
    results = {"cpu": cpu_name(), "model": args.model or "shipped", "accel_mps2": args.accel,
               "body_heights": args.body_heights,
               "fuse": args.fuse, "pitch": "fitted" if args.pitch_unknown else "given", "input_hw": input_hw or "the model's",
               "flip_average": args.flip_average,
               "note": args.note, "sets": {}}
    tracker = TrackerConfig(accel_mps2=args.accel)
    everything = PeopleScore()
    with tempfile.TemporaryDirectory() as tmp:
        for name, configs in sets.items():
            score = PeopleScore()
            for done, config in enumerate(configs, start=1):
                clip = f"{config.scenario}-{config.seed}-{config.frames}{config.folder_suffix}"
                score.add(score_clip(config, predictor, (args.clips_dir or Path(tmp)) / clip, Path(tmp) / clip,
                                     args.workers, tracker, pitch_known=not args.pitch_unknown,
                                     fuse_sources=fuse_sources))
                # after every clip: a run stopped early keeps the clips scored so far
                results["sets"][name] = {"clips_scored": f"{done} of {len(configs)}", **score.summary()}
                print(json.dumps({name: results["sets"][name]}), flush=True)
                _write(args.json, results)
            everything.add(score)
    results["all"] = everything.summary()
    print(json.dumps({"all": results["all"]}), flush=True)
    if args.calibrate:
        measured = results["all"]
        sources = [s for s in DISTANCE_SOURCES if measured["estimates"][s]]  # those measured at least once
        calibration = FusionCalibration.from_dict({  # from_dict validates what is written
            "rel_sigma": {s: measured["rel_sigma"][s] for s in sources},
            "rel_bias": {s: measured["median_rel_bias"][s] for s in sources},
            "rel_bias_cut": {s: measured["median_rel_bias_cut"][s] for s in sources
                             if measured["estimates_cut"][s] >= CUT_BIAS_MIN_FRAMES},
            "measured_on": f"{name}: {measured['person_frames']} person-frames"}).to_dict()
        write_fusion_calibration(weights, calibration)
        results["calibration"] = calibration
        print(f"wrote the fusion calibration into {weights}: {json.dumps(calibration)}")
    _write(args.json, results)


def _write(path: Path | None, results: dict) -> None:
    if path is not None:
        write_text(path, json.dumps(results, indent=2) + "\n")

if __name__ == "__main__":
    main()
