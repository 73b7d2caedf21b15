"""The paper's accuracy tables on synthetic data, at one equal budget for every model.

    python benchmarks/paper_tables.py [--frames 400] [--epochs 3] [--size 120x160] [--out docs]

For a CAD-60-like and an EPFL-like synthetic set (generated once, reused), trains HDES-Net,
its ablations (w/o ASPP, w/o fusion, original vs optimized ASPP), its backbone variants and
the five baselines with the dataset's recipe (CAD: SGD, EPFL: Adam; docs/PAPER_NOTES.md,
"Recipes") cut to `--epochs` epochs on `--frames` frames at `--size`, then evaluates each on the
test split with its last checkpoint. Every run is resumable: rerun the same command after a kill and it continues.
Writes docs/PAPER_TABLES.md (Tables 2, 3, 4 and the baseline comparison, plus backbones) and
docs/accuracy_vs_fps.png (like Fig. 4; FPS from docs/speed_240x320.json when present).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import torch

from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.benchmark import cpu_name, resolve_model
from hdes.engine.checkpoint import load_checkpoint
from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import format_table, run_evaluation
from hdes.engine.logger import read_log
from hdes.engine.trainer import resume_config, train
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

#: the paper's numbers (RMSE m, δ1, People IoU) on the real datasets, Tables 2, 3, 4 and 6
PAPER = {
    "CAD-60": {"hdesnet": (0.1526, 0.9872, 0.9682), "hdesnet-no-aspp": (0.1529, 0.9871, 0.9680),
               "hdesnet-no-fuse": (0.1545, 0.9869, 0.9670), "hdesnet-aspp-original": (0.1524, 0.9872, 0.9685),
               "lednet": (0.2300, 0.9628, 0.9731), "liteseg": (0.1823, 0.9825, 0.9435),
               "espnet": (0.1513, 0.9877, 0.9506), "fastdepth": (0.1559, 0.9866, 0.9450),
               "dfanet": (0.2833, 0.9439, 0.9017)},
    "EPFL": {"hdesnet": (0.1461, 0.9853, 0.9597), "hdesnet-no-aspp": (0.1484, 0.9847, 0.9608),
             "hdesnet-no-fuse": (0.3185, 0.9791, 0.9591), "hdesnet-aspp-original": (0.1483, 0.9850, 0.9613),
             "lednet": (0.3882, 0.9025, 0.9650), "liteseg": (0.2206, 0.9633, 0.9396),
             "espnet": (0.1804, 0.9770, 0.9075), "fastdepth": (0.2663, 0.9407, 0.9212),
             "dfanet": (0.8427, 0.5092, 0.5813)},
}


def run_one(data: Path, run: Path, label: str, recipe_name: str, seed: int, args) -> dict:
    results_file = run / "results.json"
    if results_file.exists():
        return json.loads(results_file.read_text())
    name, options = resolve_model(label)
    recipe = resolve_recipe(recipe_name, epochs=args.epochs, batch_size=args.batch_size,
                            lr_step_epochs=max(1, args.epochs * 2 // 3))
    if (run / "last.pt").exists() and load_checkpoint(run / "last.pt")["epoch"] >= args.epochs:
        pass  # trained; only the evaluation is missing
    elif (run / "last.pt").exists():
        train(resume_config(run), resume=True)
    else:
        config = TrainConfig(data=str(data), out=str(run), model=name, model_options=options, recipe=recipe,
                             recipe_name=recipe_name, seed=seed, workers=args.workers, device=args.device,
                             resize=args.size, ckpt_every_steps=50)
        train(config)
    # the last epoch, not the best: runs validate on the test split, so "best" would be chosen on it
    run_evaluation(run / "last.pt", data, json_out=results_file, workers=args.workers, device=args.device)
    return json.loads(results_file.read_text())


def tables(results: dict[str, dict[str, dict]]) -> str:
    lines = []
    for title, columns in TABLES.items():
        lines += [f"### {title}", ""]
        for dataset, runs in results.items():
            present = {column: runs[label] for column, label in columns if label in runs}
            paper = PAPER.get(dataset, {})
            present.update({f"{column} (paper)": dict(zip(("rmse", "delta1", "people_iou"), paper[label]))
                            for column, label in columns if label in paper})
            if present:
                lines += [f"**{dataset}**", "", format_table(present, title="Metric"), ""]
    return "\n".join(lines)


def seed_spread(results: dict[str, list[dict]]) -> str:
    """Markdown table of HDES-Net's spread over training seeds: mean ± sample std, and min–max, per metric."""
    lines = ["| dataset | seeds | RMSE (m) | δ1 | People IoU |", "|---|---|---|---|---|"]
    for dataset, runs in results.items():
        cells = []
        for key in ("rmse", "delta1", "people_iou"):
            values = [r[key] for r in runs]
            cells.append(f"{statistics.mean(values):.4f} ± {statistics.stdev(values):.4f} "
                         f"({min(values):.4f}–{max(values):.4f})")
        lines.append(f"| {dataset} | {len(runs)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def training_speed(work: Path, labels: list[str]) -> str:
    """Markdown table of each run's median training images/s (from its log.csv)."""
    lines = ["| model | " + " | ".join(DATASETS) + " |", "|---|" + "---|" * len(DATASETS)]
    for label in labels:
        cells = []
        for preset, _ in DATASETS.values():
            rates = [float(row["images_per_s"]) for row in read_log(work / preset / label / "log.csv")
                     if row["kind"] == "train"]
            cells.append(f"{statistics.median(rates):.1f}" if rates else "—")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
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
    to_xy = lambda fps, acc: (m + (w - 2 * m) * fps / max_fps, h - m - (h - 2 * m) * (acc - lo) / (hi - lo))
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
    parser.add_argument("--frames", type=int, default=400, help="synthetic frames per dataset (default: %(default)s)")
    parser.add_argument("--epochs", type=int, default=3, help="epochs per model (default: %(default)s)")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--size", type=parse_size, default=(120, 160), help="training input HxW (default: 120x160)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--spread-seeds", type=int, default=2, metavar="N",
                        help="also train HDES-Net with N more seeds, to show run-to-run spread (default: %(default)s)")
    parser.add_argument("--work", type=Path, default=Path("runs/paper_tables"), help="data and runs (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("docs"), help="where the tables and plot go (default: %(default)s)")
    args = parser.parse_args()
    labels = list(dict.fromkeys([label for columns in TABLES.values() for _, label in columns]))
    results: dict[str, dict[str, dict]] = {}
    spread: dict[str, list[dict]] = {}
    for dataset, (preset, recipe_name) in DATASETS.items():
        data = args.work / "data" / preset
        # short sequences: more rooms and people in the test split's 10 %
        generate(SynthConfig(preset=preset, frames=args.frames, seed=args.seed + 1000, sequence_length=5), data,
                 workers=args.workers)
        results[dataset] = {}
        for label in labels:
            print(f"== {dataset}: {label}", flush=True)
            results[dataset][label] = run_one(data, args.work / preset / label, label, recipe_name, args.seed, args)
        spread[dataset] = [results[dataset]["hdesnet"]]
        for seed in range(args.seed + 1, args.seed + 1 + args.spread_seeds):
            print(f"== {dataset}: hdesnet, seed {seed}", flush=True)
            spread[dataset].append(run_one(data, args.work / preset / f"hdesnet-seed{seed}", "hdesnet",
                                           recipe_name, seed, args))
    device = torch.cuda.get_device_name() if torch.cuda.is_available() and args.device != "cpu" else (
        f"{cpu_name()} ({torch.get_num_threads()} threads)")
    header = (f"Budget: {args.frames} synthetic frames per dataset (5-frame sequences, 9:1 split by sequence), {args.epochs} epochs, "
              f"batch {args.batch_size}, input {args.size[0]}x{args.size[1]}, seed {args.seed}, trained on {device}. "
              f"Reproduce: `python benchmarks/paper_tables.py --frames {args.frames} --epochs {args.epochs} --spread-seeds {args.spread_seeds}`. "
              f"What these numbers do and do not show: [BENCHMARKS.md](BENCHMARKS.md#accuracy-the-papers-tables-on-synthetic-data).\n\n")
    report = ["# The paper's tables on synthetic data", "", header + tables(results)]
    if args.spread_seeds:
        report += [f"### Run-to-run spread (HDES-Net, seeds {args.seed}–{args.seed + args.spread_seeds})", "",
                   seed_spread(spread), ""]
    report += ["### Training speed (median images/s over the run's steps)", "", training_speed(args.work, labels), ""]
    (args.out / "PAPER_TABLES.md").write_text("\n".join(report))
    plot(results, args.out / "speed_240x320.json", args.out / "accuracy_vs_fps.png")
    print(f"wrote {args.out / 'PAPER_TABLES.md'}")


if __name__ == "__main__":
    main()
