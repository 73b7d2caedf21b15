"""Would a per-person distance head help? A linear probe on the frozen network's features.

    python benchmarks/person_head_probe.py [--weights PATH] [--train-data runs/data/v5-cad60]
                                           [--train-frames 3000] [--data runs/selection-cad60-scenes]
                                           [--out docs/person_head_probe.json]

For every ground-truth person, the network (at its 120×160 input, from the frame cache) gives
the median of its depth over the person's mask and the decoder's features (96 channels at
stride 4) averaged over the mask. A ridge regression from those features, the log median depth
and the person's box and position to the log true distance is fitted on the persons of
--train-frames training frames (frames the weights were trained on) and scored on the persons
of --data (the CAD-60-like selection set by default), beside the median of the depth with one
log scale fitted on the same training persons. Both errors are median |relative error|, on
the training persons and on --data. A probe far better than the median on --data says that a
person distance head on these features would pay; one better only on the training persons says
the features know the training scenes, not distance.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import torch

from hdes.data.format import IGNORE_LABEL, write_text
from hdes.data.frame_cache import open_frame_cache
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import model_from_checkpoint

INPUT_HW = (120, 160)  # the shipped network's input
MIN_PIXELS = 20
RIDGE = (1.0, 10.0, 100.0)


def person_rows(model: torch.nn.Module, data: Path, split: str | None, frames: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, F) features, (N,) log median network depth and (N,) log true distance of every person
    of the first `frames` frames of `data` (its `split`, or all). The depth is in canonical units
    (their scale is a constant the fits absorb); the features are the pooled decoder channels,
    that log depth, box height and width, mask share and lowest row (fractions of the input)."""
    features: dict[str, torch.Tensor] = {}
    hook = model.decoder.register_forward_hook(lambda module, inputs, output: features.__setitem__("decoder", output))
    cache = open_frame_cache(data, INPUT_HW)
    names = cache.meta["frames"]
    if split:
        keep = set((data / "splits" / f"{split}.txt").read_text().split())
        names = [n for n in names if n in keep]
    rows, log_depths, targets = [], [], []
    for start in range(0, min(frames, len(names)), 32):
        batch = [cache.arrays_of(n) for n in names[start:min(start + 32, frames)]]
        image = torch.from_numpy(np.stack([b[0] for b in batch])).permute(0, 3, 1, 2).float() / 255
        with torch.no_grad():
            depth = model(image)["depth"][:, 0].numpy()
        decoder = features["decoder"].numpy()
        out_hw, feature_hw = depth.shape[1:], decoder.shape[2:]
        for b, (_, true_m, instance, _) in enumerate(batch):
            for person in np.unique(instance[(instance > 0) & (instance != IGNORE_LABEL)]):
                mask = (instance == person) & (true_m > 0)
                if mask.sum() < MIN_PIXELS:
                    continue
                at_output = cv2.resize(mask.astype(np.float32), out_hw[::-1], interpolation=cv2.INTER_AREA) >= 0.5
                share = cv2.resize(mask.astype(np.float32), feature_hw[::-1], interpolation=cv2.INTER_AREA)
                if not at_output.any():
                    continue
                pooled = (decoder[b] * share).sum(axis=(1, 2)) / share.sum()
                ys, xs = np.nonzero(mask)
                log_depths.append(np.log(np.median(depth[b][at_output])))
                rows.append(np.concatenate([pooled, [log_depths[-1], np.ptp(ys) / INPUT_HW[0], np.ptp(xs) / INPUT_HW[1],
                                                     mask.mean(), ys.max() / INPUT_HW[0]]]))
                targets.append(np.log(np.median(true_m[mask])))
    hook.remove()
    return np.array(rows), np.array(log_depths), np.array(targets)


def median_relative(log_estimate: np.ndarray, log_truth: np.ndarray) -> float:
    return float(np.median(np.abs(np.expm1(log_estimate - log_truth))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", type=Path, default=default_model_path())
    parser.add_argument("--train-data", type=Path, default=Path("runs/data/v5-cad60"))
    parser.add_argument("--train-frames", type=int, default=3000)
    parser.add_argument("--data", type=Path, default=Path("runs/selection-cad60-scenes"))
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("docs/person_head_probe.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    model, _ = model_from_checkpoint(args.weights)
    model.eval()
    x_train, depth_train, y_train = person_rows(model, args.train_data, "train", args.train_frames)
    x_test, depth_test, y_test = person_rows(model, args.data, None, args.frames)
    scale = np.median(y_train - depth_train)  # canonical units -> metres, one constant
    result = {"weights": str(args.weights), "train_data": str(args.train_data), "data": str(args.data),
              "train_persons": len(y_train), "persons": len(y_test),
              "median_of_depth": {"train": median_relative(depth_train + scale, y_train),
                                  "data": median_relative(depth_test + scale, y_test)},
              "probe": {}}
    mean, std = x_train.mean(axis=0), x_train.std(axis=0) + 1e-6
    a, a_test = (np.c_[(x - mean) / std, np.ones(len(x))] for x in (x_train, x_test))  # standardised, with an offset
    for ridge in RIDGE:
        weights = np.linalg.solve(a.T @ a + ridge * np.eye(a.shape[1]), a.T @ y_train)
        result["probe"][f"ridge {ridge:g}"] = {"train": median_relative(a @ weights, y_train),
                                               "data": median_relative(a_test @ weights, y_test)}
    write_text(args.out, json.dumps(result, indent=2) + "\n")
    print(f"{len(y_train)} training persons, {len(y_test)} persons of {args.data}; median |relative error|:")
    print(f"  median of the depth: {result['median_of_depth']['train']:.1%} (training), "
          f"{result['median_of_depth']['data']:.1%} ({args.data.name})")
    for name, errors in result["probe"].items():
        print(f"  linear probe, {name}: {errors['train']:.1%} (training), {errors['data']:.1%} ({args.data.name})")


if __name__ == "__main__":
    main()
