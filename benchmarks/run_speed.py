"""End-to-end FPS of `hdes run` beside the network-only FPS measured in the same run, with the
median time of each pipeline stage.

    python benchmarks/run_speed.py [--frames 100] [--repeats 3] [--backends openvino] [--threads 2] [--flip-average]
                                   [--weights hdesnet-120x160,hdesnet-240x320] [--json docs/run_speed.json]

Cases: 240x320 frames with JSON lines only, 480x640 frames with JSON lines only, and 240x320 frames
with the annotated video and JSON lines. The clip is synthetic (cad60, approach scenario) written as
MP4; the 480x640 clip is the same frames upscaled. The shipped weights (--weights: their names, the
default's by default) are exported per backend and run at their own input size (the Predictor
resizes); several weights run interleaved in each round, so their rates compare. "Network only" is
the rate of the backend's forward pass on a preprocessed frame (runs / their total time, like the
end-to-end rate: on a loaded machine a median would hide the slow runs that the end-to-end rate pays
for), measured before and after each case (their mean), so that both rates see the same machine
load. Each case also records the median and the mean time of every stage (`hdes run --profile`).
With --repeats the cases run that many rounds, interleaved, and "cases" gives each case's median
over the rounds (a shared VM's speed drifts by 10-20 % within minutes; the kept share drifts less).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from hdes.data.format import write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.benchmark import BACKEND_SPECS, cpu_name
from hdes.deploy.export import export_checkpoint
from hdes.deploy.predictor import DEFAULT_WEIGHTS, SHIPPED_WEIGHTS, Predictor, shipped_weights_path
from hdes.deploy.processing import preprocess
from hdes.perception.demo import write_clip_video
from hdes.perception.pipeline import RunConfig, run

CASES = (("240x320", "JSON lines", False), ("480x640", "JSON lines", False), ("240x320", "annotated video", True))


def network_fps(predictor: Predictor, frame_hw: tuple[int, int], repeats: int = 50) -> float:
    """Frames per second of the backend's forward pass alone (`repeats` runs / their total time,
    after 5 warm-up runs; two passes a frame with flip averaging)."""
    x = preprocess(np.zeros((1, *frame_hw, 3), np.uint8), predictor.input_hw)
    times = []
    for i in range(repeats + 5):
        start = time.perf_counter()
        for _ in range(2 if predictor.flip_average else 1):
            predictor.backend.run(x)
        if i >= 5:
            times.append(time.perf_counter() - start)
    return len(times) / float(np.sum(times))


def upscaled(video: Path, out: Path, size: tuple[int, int]) -> Path:
    capture = cv2.VideoCapture(str(video))
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (size[1], size[0]))
    while (frame := capture.read())[0]:
        writer.write(cv2.resize(frame[1], (size[1], size[0]), interpolation=cv2.INTER_LINEAR))
    writer.release()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=1, help="rounds of all cases, interleaved (default: %(default)s)")
    parser.add_argument("--backends", default="openvino", help=f"comma separated: {', '.join(BACKEND_SPECS)}")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--flip-average", action="store_true", help="each frame averaged with its mirror image "
                                                                    "(hdes run --flip-average): the network runs twice")
    parser.add_argument("--weights", default=DEFAULT_WEIGHTS,
                        help=f"comma separated shipped weights: {', '.join(SHIPPED_WEIGHTS)} (default: %(default)s)")
    parser.add_argument("--note", default="", help="what else ran on the machine (kept in the JSON)")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    unknown = set(args.weights.split(",")) - set(SHIPPED_WEIGHTS)
    if unknown:
        parser.error(f"--weights {args.weights}: not shipped weights: {', '.join(sorted(unknown))}")
    results = {"cpu": cpu_name(), "threads": args.threads, "frames": args.frames, "flip_average": args.flip_average,
               "note": args.note, "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        generate(SynthConfig(preset="cad60", frames=args.frames, seed=8000, sequence_length=args.frames,
                             scenario="approach"), tmp / "cad60", workers=2, progress=False)
        clips = {"240x320": write_clip_video(tmp / "cad60", tmp / "cad60.mp4")}
        clips["480x640"] = upscaled(clips["240x320"], tmp / "cad60-480x640.mp4", (480, 640))
        predictors = {(name, spec): predictor_for(name, spec, args, tmp) for name in args.weights.split(",")
                      for spec in args.backends.split(",")}
        for round_ in range(1, args.repeats + 1):
            for (name, spec), predictor in predictors.items():
                for label, output, draw in CASES:
                    size = "x".join(map(str, predictor.input_hw))
                    row = {"weights": name, "model_input": size, "backend": spec, "round": round_,
                           **measure(predictor, clips[label], label, output, draw,
                                     tmp / f"out-{name}-{spec}-{label}-{draw}-{round_}")}
                    results["runs"].append(row)
                    print(json.dumps(row), flush=True)
    case_of = lambda r: (r["weights"], r["backend"], r["frames"], r["output"])  # noqa: E731
    results["cases"] = [median_case([r for r in results["runs"] if case_of(r) == case])
                        for case in dict.fromkeys(map(case_of, results["runs"]))]
    for case in results["cases"]:
        print(json.dumps(case), flush=True)
    if args.json:
        write_text(args.json, json.dumps(results, indent=2) + "\n")


def predictor_for(name: str, spec: str, args: argparse.Namespace, tmp: Path) -> Predictor:
    """The shipped weights `name` on backend `spec`, exported at their own input size where it needs an export."""
    backend, precision = BACKEND_SPECS[spec]
    path = shipped_weights_path(name)
    if backend != "torch":  # exported at the weights' training size
        path = export_checkpoint(path, "onnx" if backend == "onnxruntime" else "openvino",
                                 tmp / f"{name}-{spec}.{'onnx' if backend == 'onnxruntime' else 'xml'}",
                                 precision=precision, calib=tmp / "cad60")
    return Predictor(path, backend=backend, threads=args.threads, flip_average=args.flip_average)


def measure(predictor: Predictor, clip: Path, label: str, output: str, draw: bool, out: Path) -> dict:
    """One case: `hdes run` on the clip, between two network-only measurements."""
    frame_hw = tuple(int(v) for v in label.split("x"))
    before = network_fps(predictor, frame_hw)
    summary = run(str(clip), predictor, RunConfig(out=out, draw=draw))
    network = (before + network_fps(predictor, frame_hw)) / 2
    return {"frames": label, "output": output, "end_to_end_fps": round(summary.fps, 1),
            "network_only_fps": round(network, 1), "kept": round(summary.fps / network, 3),
            "frames_processed": summary.frames,
            "stages_ms": {stage: round(ms, 3) for stage, ms in summary.profile().items()},
            "stages_mean_ms": {stage: round(float(np.mean(summary.stage_ms[stage])), 3) for stage in summary.profile()}}


def median_case(rounds: list[dict]) -> dict:
    """A case's median over its rounds: rates, kept share and each stage's median time."""
    median = lambda values: round(float(np.median(values)), 3)  # noqa: E731
    return {**{key: rounds[0][key] for key in ("weights", "model_input", "backend", "frames", "output")},
            "rounds": len(rounds), **{key: median([r[key] for r in rounds])
                                      for key in ("end_to_end_fps", "network_only_fps", "kept")},
            "kept_range": [min(r["kept"] for r in rounds), max(r["kept"] for r in rounds)],
            "stages_ms": {stage: median([r["stages_ms"][stage] for r in rounds]) for stage in rounds[0]["stages_ms"]}}


if __name__ == "__main__":
    main()
