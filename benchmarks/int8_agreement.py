"""How much of each weights file's depth its INT8 export keeps, with two calibration methods.

    python benchmarks/int8_agreement.py [NAME=WEIGHTS ...]     (default: the shipped weights)

On the 24 synthetic frames of tests/test_deploy.py's INT8 test (seed 4242), each weights file is
exported to fp32 ONNX at its training size and quantised as `hdes export --precision int8` does
(QDQ, per-channel 7-bit weights), once with MinMax and once with Percentile activation ranges,
calibrated on the same frames. Printed: the share of depth pixels within 1.25x of the fp32 model's
(the test asks 99.5 %). Sitting 32 (docs/TRAINING.md, items 7 and 11) measured the 240x320 stages
with it.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from hdes.data.format import frame_paths, read_index, read_rgb
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.backends import model_info, read_onnx_info
from hdes.deploy.export import calibration_frames, export, quantize_int8
from hdes.deploy.predictor import DEFAULT_WEIGHTS, Predictor, default_model_path
from hdes.engine.checkpoint import model_from_checkpoint


def depth_agreement(reference, results) -> float:
    """The share of pixels whose depths agree within 1.25x."""
    ratio = np.concatenate([np.maximum(a.depth_m / np.maximum(b.depth_m, 1e-6),
                                       b.depth_m / np.maximum(a.depth_m, 1e-6)).ravel()
                            for a, b in zip(reference, results)])
    return float(np.mean(ratio < 1.25))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("weights", nargs="*", metavar="NAME=WEIGHTS", help="default: the shipped weights")
    args = parser.parse_args()
    named = [item.split("=", 1) for item in args.weights] or [(DEFAULT_WEIGHTS, str(default_model_path()))]
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        generate(SynthConfig(frames=24, seed=4242, sequence_length=6), root / "data", progress=False)
        frames = [read_rgb(frame_paths(root / "data", r.frame)["rgb"]) for r in read_index(root / "data")]
        for name, weights in named:
            model, checkpoint = model_from_checkpoint(Path(weights))
            info = model_info(model, "hdesnet", checkpoint["config"]["model_options"],
                              tuple(checkpoint["config"]["resize"]))
            onnx = export(model, info, "onnx", root / f"{name}.onnx")
            reference = Predictor(Path(weights)).predict(frames)
            for method in ("MinMax", "Percentile"):
                out = quantize_int8(onnx, root / f"{name}-{method}.onnx",
                                    calibration_frames(root / "data", read_onnx_info(onnx), 64), calibration=method)
                agreement = depth_agreement(reference, Predictor(out, backend="onnxruntime").predict(frames))
                print(f"{name}: INT8 ({method}) keeps {100 * agreement:.2f} % of the depth pixels within "
                      f"1.25x of fp32", flush=True)


if __name__ == "__main__":
    main()
