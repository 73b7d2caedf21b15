"""Choose a training run's step on fresh scenes that nothing else uses.

    python scripts/choose_step.py runs/v21-hdesnet [--figure docs/step_choice_stage21.png]

A run trained with `--keep-validated` keeps the fp32 weights of every validated step in
RUN/steps/. Each is scored, as fp16 as it would ship, on the step-choice sets: 400 fresh
CAD-60-like, 400 EPFL-like and 400 robot-camera scenes, one scene per frame (seeds 8200-8202, used
for nothing else: not for training, not by the selection rule of scripts/publish_weights.py, not by
the model card). The chosen step has the lowest median person distance error over the people of the
three sets pooled. The shipped weights are scored beside them, for reference only. The chosen path
is printed last and written to RUN/steps/choice.json with every step's numbers (--figure draws them against the step); judge it with `scripts/check_stage.sh RUN STAGE RUN/steps/stepN.safetensors`.

Why (sitting 21): the run's own validation split, near-range CAD-60-like frames, kept improving in
stage 20 while the selection sets got worse, so it no longer says which step is best on scenes.
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import tempfile
from pathlib import Path

from publish_weights import scene_set_folder, score

from hdes.data.format import write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import load_checkpoint, save_weights

STEP_CHOICE = {"cad60": SynthConfig(preset="cad60", frames=400, seed=8200, sequence_length=1),
               "epfl": SynthConfig(preset="epfl", frames=400, seed=8201, sequence_length=1),
               "robot": SynthConfig(preset="robot", frames=400, seed=8202, sequence_length=1)}


def step_of(path: Path) -> int:
    """N of RUN/steps/stepN.safetensors."""
    return int(path.stem.removeprefix("step"))


def step_files(run: Path) -> list[Path]:
    """RUN/steps/stepN.safetensors, in the order of N."""
    files = [path for path in (run / "steps").glob("step*.safetensors") if re.fullmatch(r"step\d+", path.stem)]
    if not files:
        raise SystemExit(f"{run}/steps: no kept weights; train the run with --keep-validated")
    return sorted(files, key=step_of)


def draw(rows: list[dict], shipped: dict, run: Path, out: Path) -> None:
    """Each step's median person distance error (%), pooled and per set, the shipped weights' dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.5, 3.6))
    steps = [row["step"] for row in rows]
    for key, colour in (("pooled", "black"), *zip(STEP_CHOICE, ("tab:blue", "tab:orange", "tab:green"))):
        axes.plot(steps, [100 * row[key] for row in rows], "o-", color=colour, label=key)
        axes.axhline(100 * shipped[key], color=colour, linestyle="--", linewidth=0.8)
    axes.set(xlabel="training step (batch 16)", ylabel="person distance error, median (%)",
             title=f"{run.name}: kept steps on the step-choice scenes (dashed: shipped weights)")
    axes.title.set_fontsize(9)
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.2))
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--figure", type=Path, help="also draw the steps' errors into this PNG")
    args = parser.parse_args()
    sets = {name: scene_set_folder("stepchoice", name, synth) for name, synth in STEP_CHOICE.items()}
    for name, synth in STEP_CHOICE.items():
        generate(synth, sets[name], workers=2)

    def row(label: str, fp16: Path) -> dict:
        results = {name: score(fp16, data, "all") for name, data in sets.items()}
        pooled = statistics.median(e for r in results.values() for e in r["person_distance_rel_each"])
        print(f"{label}: person distance error pooled {100 * pooled:.2f} %, "
              + ", ".join(f"{name} {100 * r['person_distance_rel']:.2f} %" for name, r in results.items()))
        return {"pooled": pooled, **{name: r["person_distance_rel"] for name, r in results.items()},
                **{f"{name}_people_iou": r["people_iou"] for name, r in results.items()}}

    shipped = row(f"shipped weights ({default_model_path()}, reference only)", default_model_path())
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in step_files(args.run):
            step = step_of(path)
            fp16 = Path(tmp) / path.name
            save_weights(fp16, load_checkpoint(path))
            rows.append({"weights": str(path), "step": step, **row(f"step {step}", fp16)})
    chosen = min(rows, key=lambda row: row["pooled"])
    write_text(args.run / "steps" / "choice.json",
               json.dumps({"chosen": chosen, "steps": rows, "shipped": shipped}, indent=2) + "\n")
    if args.figure is not None:
        draw(rows, shipped, args.run, args.figure)
        print(f"wrote {args.figure}")
    print(f"chosen: {chosen['weights']}")


if __name__ == "__main__":
    main()
