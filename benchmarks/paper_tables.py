"""The paper's accuracy tables on synthetic data, at one equal budget for every model.

    python benchmarks/paper_tables.py [--frames 400] [--epochs 3] [--size 120x160] [--out docs]

For a CAD-60-like and an EPFL-like synthetic set (generated once, reused), trains HDES-Net,
its ablations (w/o ASPP, w/o fusion, original vs optimized ASPP), its backbone variants and
the five baselines with the dataset's recipe (CAD: SGD, EPFL: Adam; shared/paper/README.md
item 10) cut to `--epochs` epochs on `--frames` frames at `--size`, then evaluates each on the
test split with its last checkpoint. Every run is resumable: rerun the same command after a kill and it continues.
Writes docs/PAPER_TABLES.md (Tables 2, 3, 4 and the baseline comparison, plus backbones) and
docs/accuracy_vs_fps.png (like Fig. 4; FPS from docs/speed_240x320.json when present).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from hdes.data.synth.generator import SynthConfig, generate
from hdes.engine.checkpoint import load_checkpoint
from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import format_table, run_evaluation
from hdes.engine.trainer import resume_config, train
from hdes.models import VARIANTS
from hdes.models.summary import parse_size

DATASETS = {"CAD-60": ("cad60", "cad"), "EPFL": ("epfl", "epfl")}
BASELINES = ("lednet", "liteseg", "espnet", "fastdepth", "dfanet")
TABLES = {
    "Table 2: ASPP": [("w/o ASPP", "hdesnet-no-aspp"), ("with ASPP", "hdesnet")],
    "Table 3: semantic-to-depth fusion": [("w/o fuse", "hdesnet-no-fuse"), ("fuse", "hdesnet")],
    "Table 4: structure optimization": [("w/o optimization", "hdesnet-aspp-original"),
                                        ("with optimization", "hdesnet")],
    "Backbones (accuracy; the paper reports only their speed)": [
        ("MobileNetV2", "hdesnet-mobilenet_v2"), ("ResNet-18", "hdesnet-resnet18"), ("ResNet-50", "hdesnet-resnet50"),
        ("VGG16", "hdesnet-vgg16"), ("MobileNetV1", "hdesnet")],
    "Table 6: comparison with the baselines": [("LEDNet", "lednet"), ("LiteSeg", "liteseg"), ("ESPNet", "espnet"),
                                               ("FastDepth", "fastdepth"), ("DFANet", "dfanet"),
                                               ("HDES-Net", "hdesnet")],
}


def model_spec(label: str) -> tuple[str, dict]:
    return ("hdesnet", dict(VARIANTS[label])) if label in VARIANTS else (label, {})


def run_one(data: Path, run: Path, label: str, recipe_name: str, args) -> dict:
    results_file = run / "results.json"
    if results_file.exists():
        return json.loads(results_file.read_text())
    name, options = model_spec(label)
    recipe = resolve_recipe(recipe_name, epochs=args.epochs, batch_size=args.batch_size,
                            lr_step_epochs=max(1, args.epochs * 2 // 3))
    if (run / "last.pt").exists() and load_checkpoint(run / "last.pt")["epoch"] >= args.epochs:
        pass  # trained; only the evaluation is missing
    elif (run / "last.pt").exists():
        train(resume_config(run), resume=True)
    else:
        config = TrainConfig(data=str(data), out=str(run), model=name, model_options=options, recipe=recipe,
                             recipe_name=recipe_name, seed=args.seed, workers=args.workers, device=args.device,
                             resize=args.size, ckpt_every_steps=50)
        start = time.perf_counter()
        train(config)
        (run / "train_seconds.txt").write_text(f"{time.perf_counter() - start:.0f}\n")
    # the last epoch, not the best: runs validate on the test split, so "best" would be chosen on it
    run_evaluation(run / "last.pt", data, json_out=results_file, workers=args.workers, device=args.device)
    return json.loads(results_file.read_text())


def tables(results: dict[str, dict[str, dict]]) -> str:
    lines = []
    for title, columns in TABLES.items():
        lines += [f"### {title}", ""]
        for dataset, runs in results.items():
            present = {column: runs[label] for column, label in columns if label in runs}
            if present:
                lines += [f"**{dataset}**", "", format_table(present, title="Metric"), ""]
    return "\n".join(lines)


def plot(results: dict[str, dict[str, dict]], speed_json: Path, out: Path) -> Path | None:
    """Accuracy (δ1) against FPS (ONNX Runtime, 240x320), one marker per model, like the paper's Fig. 4."""
    from PIL import Image, ImageDraw

    if not speed_json.exists():
        return None
    speed = {r["model"]: r["fps"] for r in json.loads(speed_json.read_text())["results"]
             if r["backend"] == "onnxruntime"}
    points = [(dataset, label, runs[label]["delta1"], speed[label]) for dataset, runs in results.items()
              for label in runs if label in speed and runs[label].get("delta1") is not None]
    if not points:
        return None
    w, h, m = 900, 560, 70
    image = Image.new("RGB", (w, h), "white")
    draw = ImageDraw.Draw(image)
    max_fps = max(p[3] for p in points) * 1.1
    lo = min(p[2] for p in points) - 0.02
    hi = min(1.0, max(p[2] for p in points) + 0.02)
    to_xy = lambda fps, acc: (m + (w - 2 * m) * fps / max_fps, h - m - (h - 2 * m) * (acc - lo) / (hi - lo))  # noqa: E731
    draw.line([(m, h - m), (w - m, h - m)], fill="black")
    draw.line([(m, m), (m, h - m)], fill="black")
    draw.text((w // 2 - 120, h - m + 30), "FPS (ONNX Runtime fp32, 240x320, this CPU)", fill="black")
    draw.text((8, m - 30), "delta1", fill="black")
    for k in range(5):
        acc = lo + (hi - lo) * k / 4
        draw.text((8, to_xy(0, acc)[1] - 6), f"{100 * acc:.1f}%", fill="black")
        fps = max_fps * k / 4
        draw.text((to_xy(fps, lo)[0] - 10, h - m + 8), f"{fps:.0f}", fill="black")
    colours = {"CAD-60": (200, 40, 40), "EPFL": (40, 90, 200)}
    for dataset, label, acc, fps in points:
        x, y = to_xy(fps, acc)
        draw.ellipse([x - 5, y - 5, x + 5, y + 5], fill=colours.get(dataset, "black"))
        draw.text((x + 7, y - 6), label, fill=colours.get(dataset, "black"))
    for i, (dataset, colour) in enumerate(colours.items()):
        draw.text((w - m - 120, m + 16 * i), f"* {dataset}", fill=colour)
    image.save(out)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--epochs", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--size", type=parse_size, default=(120, 160))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--work", type=Path, default=Path("runs/paper_tables"))
    parser.add_argument("--out", type=Path, default=Path("docs"))
    args = parser.parse_args()
    labels = list(dict.fromkeys([label for columns in TABLES.values() for _, label in columns]))
    results: dict[str, dict[str, dict]] = {}
    for dataset, (preset, recipe_name) in DATASETS.items():
        data = args.work / "data" / preset
        # short sequences: more rooms and people in the test split's 10 %
        generate(SynthConfig(preset=preset, frames=args.frames, seed=args.seed + 1000, sequence_length=5), data,
                 workers=args.workers)
        results[dataset] = {}
        for label in labels:
            print(f"== {dataset}: {label}", flush=True)
            results[dataset][label] = run_one(data, args.work / preset / label, label, recipe_name, args)
    device = torch.cuda.get_device_name() if torch.cuda.is_available() and args.device != "cpu" else "CPU"
    header = (f"Budget: {args.frames} synthetic frames per dataset (5-frame sequences, 9:1 split by sequence), {args.epochs} epochs, "
              f"batch {args.batch_size}, input {args.size[0]}x{args.size[1]}, seed {args.seed}, trained on {device}. "
              f"Reproduce: `python benchmarks/paper_tables.py --frames {args.frames} --epochs {args.epochs}`.\n\n")
    (args.out / "PAPER_TABLES.md").write_text("# The paper's tables on synthetic data\n\n" + header + tables(results))
    plot(results, args.out / "speed_240x320.json", args.out / "accuracy_vs_fps.png")
    print(f"wrote {args.out / 'PAPER_TABLES.md'}")


if __name__ == "__main__":
    main()
