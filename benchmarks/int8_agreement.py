"""How much of each weights file's depth its INT8 export keeps, with and without the fp32 stem, and
what the fp32 stem costs in speed.

    python benchmarks/int8_agreement.py [NAME=WEIGHTS ...] [--rounds 5] [--seed 4242]   (default: every shipped file)

On 24 synthetic frames (seed 4242, those of tests/test_deploy.py's INT8 test; --seed renders others),
each weights file is exported to fp32 ONNX at its training size and quantised as `hdes export
--precision int8` does (QDQ, MinMax ranges, per-channel 7-bit weights, calibrated on the same frames),
once with every convolution in INT8 and once with the first `FP32_STEM_CONVS` convolutions kept fp32.
Printed, for ONNX Runtime and OpenVINO: the share of depth pixels within 1.25x of the fp32 model's
(the test asks 99.5 %), the share of pixels with the same person label, and the batch-1 latency at
2 threads, all cases timed interleaved in one run (`hdes bench speed`'s method).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from hdes.data.format import frame_paths, read_index, read_rgb
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.backends import open_backend, read_onnx_info
from hdes.deploy.benchmark import cpu_name, time_interleaved
from hdes.deploy.export import FP32_STEM_CONVS, calibration_frames, export_checkpoint, export_openvino, quantize_int8
from hdes.deploy.predictor import SHIPPED_WEIGHTS, Predictor, shipped_weights_path
from hdes.metrics import prediction_agreement


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("weights", nargs="*", metavar="NAME=WEIGHTS", help="default: every shipped weights file")
    parser.add_argument("--rounds", type=int, default=5, help="timing rounds (default 5)")
    parser.add_argument("--seed", type=int, default=4242, help="the frames' seed (default 4242, the test's)")
    args = parser.parse_args()
    named = ([item.split("=", 1) for item in args.weights]
             or [(name, str(shipped_weights_path(name))) for name in SHIPPED_WEIGHTS])
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        generate(SynthConfig(frames=24, seed=args.seed, sequence_length=6), root / "data", progress=False)
        frames = [read_rgb(frame_paths(root / "data", r.frame)["rgb"]) for r in read_index(root / "data")]
        for name, weights in named:
            onnx = export_checkpoint(Path(weights), "onnx", root / f"{name}.onnx")
            info = read_onnx_info(onnx)
            reference = Predictor(Path(weights)).predict(frames)
            for stem in (0, FP32_STEM_CONVS):
                int8 = quantize_int8(onnx, root / f"{name}-stem{stem}.onnx",
                                     calibration_frames(root / "data", info, 64), fp32_stem_convs=stem)
                for backend, path in (("onnxruntime", int8),
                                      ("openvino", export_openvino(int8, root / f"{name}-stem{stem}.xml", "int8"))):
                    depth, mask = prediction_agreement(reference, Predictor(path, backend=backend).predict(frames))
                    x = np.random.default_rng(0).random((1, 3, *info.input_hw), dtype=np.float32)
                    cases.append({"name": name, "stem": stem, "backend": backend, "depth": depth, "mask": mask,
                                  "runner": open_backend(path, backend, "cpu", 2), "x": x})
                    print(f"{name}, {stem} fp32 stem convolutions, {backend} INT8: depth {100 * depth:.2f} %, "
                          f"mask {100 * mask:.2f} %", flush=True)
        time_interleaved(cases, rounds=args.rounds, block_s=0.3, warmup=5)
    print(f"\n{cpu_name()}, 2 threads, batch 1, {args.rounds} interleaved rounds; frames of seed {args.seed}\n")
    print("| weights | fp32 stem convolutions | backend | depth within 1.25x | same person label | median ms | FPS |")
    print("|---|---|---|---|---|---|---|")
    for case in cases:
        median = float(np.median(case["times"]))
        print(f"| {case['name']} | {case['stem']} | {case['backend']} INT8 | {100 * case['depth']:.2f} % | "
              f"{100 * case['mask']:.2f} % | {median:.2f} | {1000 / median:.1f} |")


if __name__ == "__main__":
    main()
