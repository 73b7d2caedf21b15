"""Real-footage check: the person mask on OpenCV's vtest.avi against a moving-foreground reference,
and the false-positive share on person-free real photos that training never used.

    python benchmarks/real_footage.py [--model PATH] [--frames 100] [--out docs/real_footage_shipped.json]
                                      [--sheet docs/real_footage_shipped.jpg] [--input-hw HxW] [--flip-average]

vtest.avi (Debian package opencv-doc; scripts/install_real_photos.sh installs it) is a static
768x576 CCTV camera with people walking; it is test-only footage. The reference is OpenCV's MOG2
background subtractor: it sees every frame in order, the first --warmup frames only teach it the
background; its foreground (shadows excluded) is cleaned with an opening and a closing and blobs
under --min-blob pixels are dropped. Of the remaining frames, --frames are evaluated at an even
stride. Per frame:

- pred_share, moving_share: predicted person pixels / image pixels, MOG2 foreground / image pixels;
- precision: predicted person pixels within --near-px of the foreground / predicted person pixels;
- recall: foreground pixels predicted person / foreground pixels.

Aggregates are given two ways: pooled (pixel sums over all evaluated frames) and the median of the
per-frame values (frames where a value is undefined, e.g. no predicted pixel, are left out of it).
MOG2 misses people who stand still, so recall counts only moving people and precision is a lower
bound where someone stands still.

On the real photos (hdes.data.real_photos): the share of pixels marked person on each
"test_negatives" photo (person-free, held out of training; all of it is false positive) and, on
the "test_people" photos, which have no ground truth, the predicted person share only.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from tqdm import tqdm

from hdes.data.format import write_image, write_text  # hdes.data first: importing hdes.Predictor first hits an import cycle
from hdes.data.real_photos import load_photos, video_path
from hdes import Predictor
from hdes.models.summary import parse_size
from hdes.visualize import grid

#: the issue's targets for the shipped weights
TARGETS = {"precision_min": 0.6, "recall_min": 0.7, "share_ratio_within": 2.0, "negatives_share_max": 0.02}
PRED_COLOUR = np.array([255, 40, 40], np.float32)  # predicted person: red fill
MOG2_COLOUR = (0, 255, 0)  # moving foreground: green outline


@dataclass(frozen=True)
class ReferenceConfig:
    """MOG2 moving-foreground reference on a static camera."""
    warmup: int = 60  # frames that only train the background model
    history: int = 500
    var_threshold: float = 16.0
    min_blob_px: int = 150  # foreground blobs smaller than this are noise
    near_px: int = 8  # "near a moving person": within this many pixels of the foreground


@dataclass(frozen=True)
class FrameScore:
    frame: int
    pred_px: int
    moving_px: int
    pred_near_px: int  # predicted person pixels within near_px of the foreground
    moving_hit_px: int  # foreground pixels predicted person
    image_px: int
    moving_heights_px: tuple[int, ...] = ()  # height of each moving blob, frame pixels

    @property
    def precision(self) -> float:
        return self.pred_near_px / self.pred_px if self.pred_px else float("nan")

    @property
    def recall(self) -> float:
        return self.moving_hit_px / self.moving_px if self.moving_px else float("nan")


def person_mask(predictor: Predictor, rgb: np.ndarray) -> np.ndarray:
    """(H, W) bool person mask at the frame's size for an (H, W, 3) uint8 RGB frame."""
    mask = np.asarray(predictor.predict(rgb).person_mask, dtype=bool)
    if mask.shape != rgb.shape[:2]:
        mask = cv2.resize(mask.astype(np.uint8), (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_NEAREST) > 0
    return mask


def clean_foreground(raw: np.ndarray, cfg: ReferenceConfig) -> np.ndarray:
    """MOG2 output (255 foreground, 127 shadow, 0 background) -> (H, W) bool moving foreground."""
    fg = (raw == 255).astype(np.uint8)
    fg = cv2.morphologyEx(fg, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3)))
    fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (7, 7)))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(fg, connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= cfg.min_blob_px
    return keep[labels]


def score_frame(index: int, pred: np.ndarray, moving: np.ndarray, near_px: int) -> FrameScore:
    size = 2 * near_px + 1
    near = cv2.dilate(moving.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))) > 0
    _, _, stats, _ = cv2.connectedComponentsWithStats(moving.astype(np.uint8), connectivity=8)
    return FrameScore(frame=index, pred_px=int(pred.sum()), moving_px=int(moving.sum()),
                      pred_near_px=int((pred & near).sum()), moving_hit_px=int((pred & moving).sum()),
                      image_px=int(pred.size), moving_heights_px=tuple(stats[1:, cv2.CC_STAT_HEIGHT].tolist()))


def frame_count(video: Path) -> int:
    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    cap.release()
    return n


def run_video(predictor: Predictor, video: Path, frames: int, cfg: ReferenceConfig):
    """Feed every frame to MOG2; score `frames` frames after the warm-up at an even stride.

    Returns the FrameScores and, for the contact sheet, (rgb, pred, moving) of a few scored frames."""
    total = frame_count(video)
    if total <= cfg.warmup:
        raise SystemExit(f"{video}: {total} frames, not more than the {cfg.warmup}-frame MOG2 warm-up")
    wanted = set(np.linspace(cfg.warmup, total - 1, min(frames, total - cfg.warmup)).round().astype(int).tolist())
    shown = set(sorted(wanted)[:: max(1, len(wanted) // 4)][:4])
    mog2 = cv2.createBackgroundSubtractorMOG2(history=cfg.history, varThreshold=cfg.var_threshold,
                                              detectShadows=True)
    cap = cv2.VideoCapture(str(video))
    scores, samples = [], []
    for index in tqdm(range(total), desc="vtest frames", unit="frame"):
        ok, bgr = cap.read()
        if not ok:
            break
        raw = mog2.apply(bgr)
        if index not in wanted:
            continue
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        moving = clean_foreground(raw, cfg)
        pred = person_mask(predictor, rgb)
        scores.append(score_frame(index, pred, moving, cfg.near_px))
        if index in shown:
            samples.append((rgb, pred, moving))
    cap.release()
    if not scores:
        raise SystemExit(f"{video}: no frame could be decoded; reinstall opencv-doc")
    return scores, samples


def _median(values) -> float | None:
    values = [v for v in values if v == v]
    return float(np.median(values)) if values else None


def summarize_video(scores: list[FrameScore], frame_height_px: int, input_height_px: int) -> dict:
    """Pooled and per-frame-median shares, precision and recall; the moving people's median height
    in frame pixels and at the network's input (people smaller than any in training are missed)."""
    s = {k: sum(getattr(f, k) for f in scores) for k in ("pred_px", "moving_px", "pred_near_px", "moving_hit_px",
                                                          "image_px")}
    pred_share, moving_share = s["pred_px"] / s["image_px"], s["moving_px"] / s["image_px"]
    heights = [h for f in scores for h in f.moving_heights_px]
    height = float(np.median(heights)) if heights else None
    return {
        "frames": len(scores),
        "moving_height_px": {"frame": height,
                             "network_input": height * input_height_px / frame_height_px if height else None},
        "pooled": {"pred_share": pred_share, "moving_share": moving_share,
                   "share_ratio": pred_share / moving_share if moving_share else None,
                   "precision": s["pred_near_px"] / s["pred_px"] if s["pred_px"] else None,
                   "recall": s["moving_hit_px"] / s["moving_px"] if s["moving_px"] else None},
        "median_per_frame": {"pred_share": _median(f.pred_px / f.image_px for f in scores),
                             "moving_share": _median(f.moving_px / f.image_px for f in scores),
                             "precision": _median(f.precision for f in scores),
                             "recall": _median(f.recall for f in scores)},
    }


def photo_shares(predictor: Predictor, split: str, max_side: int) -> tuple[list[float], list]:
    """Predicted person share of each photo of a real-photo split, and the (rgb, pred) pairs."""
    photos = load_photos(split, max_side=max_side)
    out = []
    for rgb in tqdm(photos, desc=f"{split} photos", unit="photo"):
        out.append((rgb, person_mask(predictor, np.ascontiguousarray(rgb))))
    return [float(p.mean()) for _, p in out], out


def share_stats(shares: list[float]) -> dict:
    if not shares:
        return {"photos": 0}
    a = np.asarray(shares)
    return {"photos": len(a), "mean_share": float(a.mean()), "median_share": float(np.median(a)),
            "max_share": float(a.max()), "photos_over_2pct": int((a > 0.02).sum())}


def targets_met(video: dict, negatives: dict) -> dict:
    pooled = video["pooled"]
    ratio = pooled["share_ratio"]
    return {"precision": pooled["precision"] is not None and pooled["precision"] >= TARGETS["precision_min"],
            "recall": pooled["recall"] is not None and pooled["recall"] >= TARGETS["recall_min"],
            "share_within_2x": ratio is not None and 1 / TARGETS["share_ratio_within"] <= ratio
            <= TARGETS["share_ratio_within"],
            "negatives_share": negatives.get("photos", 0) > 0
            and negatives["mean_share"] <= TARGETS["negatives_share_max"]}


def _panel(rgb: np.ndarray, pred: np.ndarray, moving: np.ndarray | None, width: int = 320) -> np.ndarray:
    """Predicted person pixels filled red; the moving foreground outlined green; resized to `width`."""
    out = rgb.astype(np.float32)
    out[pred] = 0.45 * out[pred] + 0.55 * PRED_COLOUR
    out = out.astype(np.uint8)
    if moving is not None:
        contours, _ = cv2.findContours(moving.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        out = cv2.drawContours(np.ascontiguousarray(out), contours, -1, MOG2_COLOUR, 2)
    h = round(rgb.shape[0] * width / rgb.shape[1])
    return np.array(Image.fromarray(out).resize((width, h), Image.BILINEAR))


def contact_sheet(samples: list, negatives: list, path: Path) -> None:
    """Top row: vtest frames; bottom row: held-out person-free photos (letterboxed to the same size)."""
    video_panels = [_panel(rgb, pred, moving) for rgb, pred, moving in samples]
    h, w = video_panels[0].shape[:2]
    photo_panels = []
    for rgb, pred in negatives[:len(video_panels)]:
        p = _panel(rgb, pred, None, width=w)
        if p.shape[0] > h:
            p = _panel(rgb, pred, None, width=max(1, round(w * h / p.shape[0])))
        canvas = np.full((h, w, 3), 255, np.uint8)
        canvas[:p.shape[0], :p.shape[1]] = p
        photo_panels.append(canvas)
    labels = ["vtest: red = predicted person, green = MOG2 moving"] + [""] * (len(video_panels) - 1)
    rows = [video_panels] + ([photo_panels] if photo_panels else [])
    write_image(path, grid(rows, labels=labels))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", type=Path, default=None, help=".pt, .safetensors or .onnx (default: the shipped weights)")
    parser.add_argument("--frames", type=int, default=100, help="vtest frames to evaluate, evenly strided")
    parser.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    parser.add_argument("--sheet", type=Path, default=None, help="write a contact sheet (JPEG for .jpg, else PNG)")
    parser.add_argument("--photo-side", type=int, default=640, help="long side of the real photos, pixels")
    parser.add_argument("--threads", type=int, default=None, help="CPU threads for the model (default: the backend's)")
    parser.add_argument("--input-hw", type=parse_size, default=None, metavar="HxW",
                        help="run the network at this input size instead of its own (torch weights): does a "
                             "larger input find the small people of vtest?")
    parser.add_argument("--flip-average", action="store_true", help="average each frame with its mirror image "
                                                                    "(hdes run --flip-average)")
    ref = ReferenceConfig()
    for name, default in asdict(ref).items():
        parser.add_argument(f"--{name.replace('_', '-')}", type=type(default), default=default)
    args = parser.parse_args()
    if args.frames < 1:
        parser.error("--frames must be >= 1")
    cfg = ReferenceConfig(**{k: getattr(args, k) for k in asdict(ref)})
    try:
        video = video_path("vtest.avi")
    except FileNotFoundError as e:
        sys.exit(f"error: {e}")
    if args.model is not None and not args.model.is_file():
        sys.exit(f"error: {args.model}: no such model file")
    try:
        predictor = Predictor(args.model, threads=args.threads, input_hw=args.input_hw, flip_average=args.flip_average)
    except (OSError, ValueError, RuntimeError, KeyError) as e:
        sys.exit(f"error: {args.model or 'shipped weights'}: cannot load the model ({e})")

    scores, samples = run_video(predictor, video, args.frames, cfg)
    video_summary = summarize_video(scores, frame_height_px=samples[0][0].shape[0],
                                    input_height_px=predictor.input_hw[0])
    neg_shares, negatives = photo_shares(predictor, "test_negatives", args.photo_side)
    people_shares, _ = photo_shares(predictor, "test_people", args.photo_side)
    neg_summary, people_summary = share_stats(neg_shares), share_stats(people_shares)
    result = {"model": str(args.model) if args.model else "shipped weights", "input_hw": predictor.input_hw,
              "flip_average": args.flip_average, "video": str(video),
              "reference": asdict(cfg), "vtest": video_summary,
              "test_negatives": neg_summary, "test_people_predicted_share": people_summary,
              "targets": TARGETS, "targets_met": targets_met(video_summary, neg_summary),
              "per_frame": [dict(asdict(f), precision=f.precision if f.pred_px else None,
                                 recall=f.recall if f.moving_px else None) for f in scores]}
    p, m = video_summary["pooled"], video_summary["median_per_frame"]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    print(f"vtest, {len(scores)} frames        pooled   median/frame")
    for key in ("pred_share", "moving_share", "precision", "recall"):
        print(f"  {key:<22} {fmt(p[key]):>8} {fmt(m[key]):>12}")
    print(f"  share ratio (pred/moving) {fmt(p['share_ratio'])}")
    heights = video_summary["moving_height_px"]
    if heights["frame"]:
        print(f"  moving people: median height {heights['frame']:.0f} px in the frame, "
              f"{heights['network_input']:.0f} px at the {predictor.input_hw[0]}-px-high network input")
    if neg_summary["photos"]:
        print(f"test_negatives, {neg_summary['photos']} photos: mean person share {neg_summary['mean_share']:.3f}, "
              f"median {neg_summary['median_share']:.3f}, {neg_summary['photos_over_2pct']} over 2 %")
    if people_summary["photos"]:
        print(f"test_people, {people_summary['photos']} photos: mean predicted person share "
              f"{people_summary['mean_share']:.3f} (no ground truth)")
    print("targets met: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in result["targets_met"].items()))
    if args.out:
        write_text(args.out, json.dumps(result, indent=2) + "\n")
    if args.sheet:
        contact_sheet(samples, negatives, args.sheet)


if __name__ == "__main__":
    main()
