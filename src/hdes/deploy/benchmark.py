"""`hdes bench speed`: batch-1 latency of models on backends, interleaved in blocks so ratios hold.

Models are exported once per input size (random weights: speed does not depend on them).
Every (model, backend, size) case is warmed up, then the cases take turns, `rounds` times,
each running a block of iterations; medians and 90th percentiles are over all iterations.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..models import VARIANTS, build, names
from .backends import BACKEND_SUFFIXES, model_info, open_backend
from .export import FORMATS, export

#: backend spec -> (backend, precision)
BACKEND_SPECS = {
    "torch": ("torch", "fp32"), "onnxruntime": ("onnxruntime", "fp32"), "onnxruntime-int8": ("onnxruntime", "int8"),
    "openvino": ("openvino", "fp32"), "openvino-bf16": ("openvino", "bf16"), "openvino-int8": ("openvino", "int8"),
    "tensorrt": ("tensorrt", "fp16"), "tensorrt-int8": ("tensorrt", "int8"),
}
#: the paper's speed tables: title -> [(column label, model label)]
PAPER_TABLES = {
    "Table 4: structure optimization": [("w/o optimization", "hdesnet-aspp-original"),
                                        ("with optimization", "hdesnet")],
    "Table 5: backbones": [("MobileNetV2", "hdesnet-mobilenet_v2"), ("ResNet-18", "hdesnet-resnet18"),
                           ("ResNet-50", "hdesnet-resnet50"), ("VGG16", "hdesnet-vgg16"), ("MobileNetV1", "hdesnet")],
    "Table 7: baselines": [("LEDNet", "lednet"), ("LiteSeg", "liteseg"), ("ESPNet", "espnet"),
                           ("FastDepth", "fastdepth"), ("DFANet", "dfanet"), ("HDES-Net", "hdesnet")],
}


@dataclass(frozen=True)
class SpeedResult:
    model: str
    backend: str
    size: str
    median_ms: float
    p90_ms: float
    fps: float
    iterations: int


def resolve_model(label: str) -> tuple[str, dict]:
    """A registry name or a VARIANTS label -> (registry name, options)."""
    if label in VARIANTS:
        return "hdesnet", dict(VARIANTS[label])
    if label in names():
        return label, {}
    raise ValueError(f"unknown model {label!r}; choose from: {', '.join(dict.fromkeys(names() + list(VARIANTS)))}")


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


@torch.no_grad()
def calibrate_batchnorm(model: torch.nn.Module, size: tuple[int, int], batches: int = 3) -> torch.nn.Module:
    """Random weights leave BatchNorm's running statistics at (0, 1), so eval-mode activations shrink
    layer by layer into denormal floats that x86 computes ~100x slower. A few train-mode passes on
    random images give statistics like a trained model's; speed then means what it should."""
    model.train()
    for _ in range(batches):
        model(torch.rand(2, 3, *size))
    return model.eval()


def _random_calibration(folder: Path, size: tuple[int, int], count: int = 8) -> Path:
    from PIL import Image

    rng = np.random.default_rng(0)
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        Image.fromarray((rng.random((*size, 3)) * 255).astype(np.uint8)).save(folder / f"{i}.png")
    return folder


def time_interleaved(cases: list[dict], *, rounds: int, block_s: float, warmup: int, progress: bool = True) -> None:
    """Time each case's `runner.run(x)`, taking turns in blocks of about `block_s` seconds, `rounds` times;
    each case's per-call times (ms) are appended to its "times" list."""
    for case in cases:  # warm-up, and an estimate of each case's block length
        start = time.perf_counter()
        for _ in range(warmup):
            case["runner"].run(case["x"])
        case["block"] = max(3, int(block_s / max((time.perf_counter() - start) / warmup, 1e-4)))
    for _ in tqdm(range(rounds), desc="timing", unit="round", disable=None if progress else True):
        for case in cases:
            run, x, times = case["runner"].run, case["x"], case.setdefault("times", [])
            for _ in range(case["block"]):
                start = time.perf_counter()
                run(x)
                times.append((time.perf_counter() - start) * 1000)


def run_speed_benchmark(models: list[str], backends: list[str], sizes: list[tuple[int, int]], *,
                        threads: int = 2, rounds: int = 5, block_s: float = 0.3, warmup: int = 5,
                        device: str = "cpu", progress: bool = True) -> dict:
    torch.set_num_threads(threads)
    unknown = [b for b in backends if b not in BACKEND_SPECS]
    if unknown:
        raise ValueError(f"unknown backend {unknown[0]!r}; choose from: {', '.join(BACKEND_SPECS)}")
    cases = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for size in sizes:
            calib = None
            for label in tqdm(models, desc=f"exporting {size[0]}x{size[1]}", disable=None if progress else True):
                name, options = resolve_model(label)
                torch.manual_seed(0)
                model = calibrate_batchnorm(build(name, **options), size)
                info = model_info(model, name, options, size)
                for spec in backends:
                    backend, precision = BACKEND_SPECS[spec]
                    if backend == "torch":
                        runner = open_backend(model, "torch", device, threads)
                    else:
                        fmt = next(f for f, runner_backend in FORMATS.items() if runner_backend == backend)
                        if precision == "int8" and calib is None:
                            calib = _random_calibration(tmp / f"calib{size[0]}x{size[1]}", size)
                        path = tmp / f"{label}-{spec}-{size[0]}x{size[1]}{BACKEND_SUFFIXES[backend]}"
                        export(model, info, fmt, path, precision=precision, calib=calib)
                        runner = open_backend(path, backend, "cuda" if backend == "tensorrt" else device, threads)
                    x = np.random.default_rng(0).random((1, 3, *size), dtype=np.float32)
                    cases.append({"model": label, "backend": spec, "size": f"{size[0]}x{size[1]}",
                                  "runner": runner, "x": x})
        time_interleaved(cases, rounds=rounds, block_s=block_s, warmup=warmup, progress=progress)
    results = []
    for case in cases:
        times = np.array(case["times"])
        median = float(np.median(times))
        results.append(SpeedResult(case["model"], case["backend"], case["size"], round(median, 3),
                                   round(float(np.percentile(times, 90)), 3), round(1000 / median, 2), len(times)))
    return {"machine": {"cpu": cpu_name(), "cores": os.cpu_count(), "threads": threads,
                        "torch": torch.__version__, "date": time.strftime("%Y-%m-%d")},
            "settings": {"rounds": rounds, "block_s": block_s, "warmup": warmup, "batch": 1},
            "results": [asdict(r) for r in results]}


def markdown_report(report: dict) -> str:
    """All results, the hdesnet / fastdepth ratio, and the paper's Tables 4, 5 and 7 (FPS)."""
    rows = report["results"]
    m = report["machine"]
    lines = [f"Machine: {m['cpu']}, {m['threads']} threads, torch {m['torch']}, {m['date']}. Batch 1, "
             f"median of interleaved blocks ({report['settings']['rounds']} rounds).", "",
             "| model | backend | size | median ms | p90 ms | FPS |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['model']} | {r['backend']} | {r['size']} | {r['median_ms']:.2f} | {r['p90_ms']:.2f} | "
              f"{r['fps']:.1f} |" for r in rows]
    fps = {(r["model"], r["backend"], r["size"]): r["fps"] for r in rows}
    backends = list(dict.fromkeys(r["backend"] for r in rows))
    sizes = list(dict.fromkeys(r["size"] for r in rows))
    ratios = [(b, s, fps[("hdesnet", b, s)] / fps[("fastdepth", b, s)]) for b in backends for s in sizes
              if ("hdesnet", b, s) in fps and ("fastdepth", b, s) in fps]
    if ratios:
        lines += ["", "HDES-Net FPS / FastDepth FPS (same backend, same run):", "",
                  "| backend | size | ratio |", "|---|---|---|"]
        lines += [f"| {b} | {s} | {r:.2f}× |" for b, s, r in ratios]
    for title, columns in PAPER_TABLES.items():
        present = [(c, label) for c, label in columns if any(k[0] == label for k in fps)]
        if not present:
            continue
        lines += ["", f"**{title}** (FPS)", "", "| backend | size | " + " | ".join(c for c, _ in present) + " |",
                  "|---|---|" + "---|" * len(present)]
        for b in backends:
            for s in sizes:
                cells = [f"{fps[(label, b, s)]:.1f}" if (label, b, s) in fps else "—" for _, label in present]
                lines.append(f"| {b} | {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_report(report: dict, json_out: Path | None, markdown_out: Path | None) -> None:
    from ..data.format import write_text

    if json_out:
        write_text(Path(json_out), json.dumps(report, indent=2) + "\n")
    if markdown_out:
        write_text(Path(markdown_out), markdown_report(report))
