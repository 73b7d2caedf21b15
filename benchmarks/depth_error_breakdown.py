"""Where the whole-frame depth RMSE comes from: by true depth, at depth edges, on people, and in each
frame's overall scale.

    python benchmarks/depth_error_breakdown.py [--weights PATH] [--frames 200]
        [--data runs/fresh_scenes/cad60-who runs/data/v22-cad60-scenes-who:train] [--out docs/depth_error_breakdown.json]

Each --data is a dataset folder, optionally with `:SPLIT` (its first --frames frames of that split; all
its frames otherwise). The Predictor (the frame's intrinsics given, as `hdes eval` does) predicts each
frame and its depth is brought to the frame's size. RMSE is the dataset's as the model card reports
it: the root of the mean over frames of each frame's mean squared error over its valid pixels.
Reported beside it:
- the RMSE once each frame's prediction is rescaled by its median ratio of true to predicted depth
  (what is left when the overall scale of every frame is right);
- the RMSE without the depth-edge band (pixels within one network output pixel of a jump of more than
  5 % between neighbouring true depths), and the share of the squared error in that band;
- the share of the squared error on person pixels;
- by true depth (1 m bins): each bin's share of the pixels and of the squared error, its RMSE and
  its bias (mean predicted minus true, m).
Scoring a training set's own frames beside a fresh set tells whether the weights fit the frames
they were trained on any better than new ones.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_dilation
from tqdm import tqdm

from hdes.data.format import IGNORE_LABEL, MAX_DEPTH_M, DatasetError, frame_paths, read_depth_m, read_index, read_mask, read_rgb, read_split, write_text
from hdes.deploy.predictor import Predictor, default_model_path

EDGE_JUMP = 0.05  # neighbouring true depths differing by more than this fraction make a depth edge
BIN_M = 1.0  # width of the true-depth bins


def depth_edges(true_m: np.ndarray, valid: np.ndarray, band_px: int) -> np.ndarray:
    """(H, W) bool: pixels within band_px of a jump of more than EDGE_JUMP between 4-neighbours'
    valid true depths (m)."""
    jump = np.zeros_like(valid)
    for axis in (0, 1):
        a, b = np.moveaxis(true_m, axis, 0), np.moveaxis(valid, axis, 0)
        step = (np.abs(np.diff(a, axis=0)) > EDGE_JUMP * np.minimum(a[1:], a[:-1])) & b[1:] & b[:-1]
        edge = np.moveaxis(jump, axis, 0)  # a view: writes land in `jump`
        edge[1:] |= step
        edge[:-1] |= step
    return binary_dilation(jump, iterations=band_px)


def measure(predictor: Predictor, data: Path, split: str | None, frames: int) -> dict:
    """The breakdown over the first `frames` frames of DATA (of its `split`, or all)."""
    records = read_index(data)
    if split is not None:
        wanted = set(read_split(data, split))
        records = [record for record in records if record.frame in wanted]
    bins = int(math.ceil(MAX_DEPTH_M / BIN_M))
    squared, pixels, signed = np.zeros(bins), np.zeros(bins), np.zeros(bins)
    frame_mse, rescaled_mse, off_edge_mse, edge_share, person_share = [], [], [], [], []
    for record in tqdm(records[:frames], unit="frame", desc=f"{data.name}{':' + split if split else ''}"):
        paths = frame_paths(data, record.frame)
        true_m, instance = read_depth_m(paths["depth"]), read_mask(paths["mask"])
        prediction = predictor.predict(read_rgb(paths["rgb"]), intrinsics=record.intrinsics)
        pred_m = prediction.to_frame().depth_m.astype(np.float64)
        valid = true_m > 0
        if not valid.any():
            continue
        difference = pred_m - true_m
        error2 = difference ** 2
        total = error2[valid].sum()
        frame_mse.append(error2[valid].mean())
        scale = np.median(true_m[valid] / np.maximum(pred_m[valid], 1e-3))
        rescaled_mse.append(((scale * pred_m[valid] - true_m[valid]) ** 2).mean())
        edges = depth_edges(true_m, valid, math.ceil(true_m.shape[1] / prediction.depth_m.shape[1]))
        if (valid & ~edges).any():
            off_edge_mse.append(error2[valid & ~edges].mean())
        for shares, where in ((edge_share, edges), (person_share, (instance > 0) & (instance != IGNORE_LABEL))):
            shares.append(error2[valid & where].sum() / total if total else 0.0)
        which = np.minimum((true_m[valid] / BIN_M).astype(int), bins - 1)
        np.add.at(squared, which, error2[valid])
        np.add.at(pixels, which, 1)
        np.add.at(signed, which, difference[valid])
    by_depth = [{"true_depth_m": f"{i * BIN_M:g}-{(i + 1) * BIN_M:g}", "pixel_share": float(pixels[i] / pixels.sum()),
                 "squared_error_share": float(squared[i] / squared.sum()), "rmse_m": float(math.sqrt(squared[i] / pixels[i])),
                 "bias_m": float(signed[i] / pixels[i])} for i in range(bins) if pixels[i]]
    return {"data": str(data), "split": split or "all", "frames": len(frame_mse),
            "rmse_m": float(math.sqrt(np.mean(frame_mse))),
            "rmse_scale_corrected_m": float(math.sqrt(np.mean(rescaled_mse))),
            "rmse_off_depth_edges_m": float(math.sqrt(np.mean(off_edge_mse))),
            "squared_error_share_at_depth_edges": float(np.mean(edge_share)),
            "squared_error_share_on_people": float(np.mean(person_share)), "by_true_depth": by_depth}


def dataset_arg(text: str) -> tuple[Path, str | None]:
    """DATA or DATA:SPLIT."""
    folder, _, split = text.partition(":")
    if not (Path(folder) / "index.jsonl").is_file():
        raise argparse.ArgumentTypeError(f"{folder}: not an hdes dataset (no index.jsonl); render it first")
    if split:
        try:
            read_split(Path(folder), split)
        except DatasetError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
    return Path(folder), split or None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--data", type=dataset_arg, nargs="+",
                        default=[dataset_arg("runs/fresh_scenes/cad60-who")], metavar="DATA[:SPLIT]")
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("docs/depth_error_breakdown.json"))
    args = parser.parse_args()
    predictor = Predictor(args.weights, threads=args.threads)
    sets = [measure(predictor, data, split, args.frames) for data, split in args.data]
    write_text(args.out, json.dumps({"weights": str(args.weights), "sets": sets}, indent=1) + "\n")
    for result in sets:
        print(f"{result['data']} ({result['split']}, {result['frames']} frames): RMSE {result['rmse_m']:.3f} m, "
              f"scale-corrected {result['rmse_scale_corrected_m']:.3f} m, off depth edges "
              f"{result['rmse_off_depth_edges_m']:.3f} m; squared error at depth edges "
              f"{100 * result['squared_error_share_at_depth_edges']:.0f} %, on people "
              f"{100 * result['squared_error_share_on_people']:.0f} %")
        for row in result["by_true_depth"]:
            print(f"  {row['true_depth_m']:>5} m: {100 * row['pixel_share']:5.1f} % of pixels, "
                  f"{100 * row['squared_error_share']:5.1f} % of squared error, RMSE {row['rmse_m']:.2f} m, "
                  f"bias {row['bias_m']:+.2f} m")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
