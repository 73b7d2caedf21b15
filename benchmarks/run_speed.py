"""End-to-end FPS of `hdes run` (capture -> model -> people -> annotated video + JSON lines)
beside the model-only rate, at 240x320 and 480x640, for each backend.

    python benchmarks/run_speed.py [--frames 100] [--backends torch,onnxruntime,openvino-bf16]

Clips are synthetic (cad60 at 320x240, cad120 at 640x480) written as MP4; the shipped weights
are exported per backend. The model runs at its own input size (the Predictor resizes).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.benchmark import BACKEND_SPECS, cpu_name
from hdes.deploy.export import export_checkpoint
from hdes.deploy.predictor import Predictor, default_model_path
from hdes.engine.checkpoint import load_checkpoint
from hdes.perception.demo import write_clip_video
from hdes.perception.pipeline import RunConfig, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--backends", default="torch,onnxruntime,openvino,openvino-bf16")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    config = load_checkpoint(default_model_path())["config"]
    size = tuple(config["resize"]) if config.get("resize") else (240, 320)
    results = {"cpu": cpu_name(), "threads": args.threads, "model_input": f"{size[0]}x{size[1]}", "runs": []}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        clips = {}
        for preset, label in (("cad60", "240x320"), ("cad120", "480x640")):
            generate(SynthConfig(preset=preset, frames=args.frames, seed=8000, sequence_length=args.frames,
                                 scenario="approach"), tmp / preset, workers=2, progress=False)
            clips[label] = write_clip_video(tmp / preset, tmp / f"{preset}.mp4")
        for spec in args.backends.split(","):
            backend, precision = BACKEND_SPECS[spec]
            if backend == "torch":
                path = default_model_path()
            else:
                path = export_checkpoint(default_model_path(), "onnx" if backend == "onnxruntime" else "openvino",
                                         tmp / f"m-{spec}.{'onnx' if backend == 'onnxruntime' else 'xml'}",
                                         precision=precision, input_hw=size, calib=tmp / "cad60")
            predictor = Predictor(path, backend=backend, threads=args.threads)
            for label, clip in clips.items():
                summary = run(str(clip), predictor, RunConfig(out=tmp / f"out-{spec}-{label}"))
                row = {"backend": spec, "frames": label, "end_to_end_fps": round(summary.fps, 1),
                       "model_and_people_fps": round(summary.model_fps, 1), "frames_processed": summary.frames}
                results["runs"].append(row)
                print(json.dumps(row), flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
