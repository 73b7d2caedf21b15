"""Choose a training run's step on fresh scenes that nothing else uses.

    python scripts/choose_step.py runs/v21-hdesnet

A run trained with `--keep-validated` keeps the fp32 weights of every validated step in
RUN/steps/. Each is scored, as fp16 as it would ship, on the step-choice sets: 400 fresh
CAD-60-like, 400 EPFL-like and 400 robot-camera scenes, one scene per frame (seeds 8200-8202, used
for nothing else: not for training, not by the selection rule of scripts/publish_weights.py, not by
the model card). The chosen step has the lowest median person distance error over the people of the
three sets pooled. Its path is printed last and written to RUN/steps/choice.json with every step's
numbers; judge it with `scripts/check_stage.sh RUN STAGE RUN/steps/stepN.safetensors`.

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

from publish_weights import score

from hdes.data.format import write_text
from hdes.data.synth.generator import SynthConfig, generate
from hdes.engine.checkpoint import load_checkpoint, save_weights

STEP_CHOICE = {"cad60": SynthConfig(preset="cad60", frames=400, seed=8200, sequence_length=1),
               "epfl": SynthConfig(preset="epfl", frames=400, seed=8201, sequence_length=1),
               "robot": SynthConfig(preset="robot", frames=400, seed=8202, sequence_length=1)}


def step_files(run: Path) -> list[Path]:
    """RUN/steps/stepN.safetensors, in the order of N."""
    files = [path for path in (run / "steps").glob("step*.safetensors") if re.fullmatch(r"step\d+", path.stem)]
    if not files:
        raise SystemExit(f"{run}/steps: no kept weights; train the run with --keep-validated")
    return sorted(files, key=lambda path: int(path.stem[4:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    args = parser.parse_args()
    sets = {}
    for name, synth in STEP_CHOICE.items():
        sets[name] = Path(f"runs/stepchoice{synth.frames}-{name}-{synth.seed}")
        generate(synth, sets[name], workers=2)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for path in step_files(args.run):
            fp16 = Path(tmp) / f"{path.stem}.safetensors"
            save_weights(fp16, load_checkpoint(path))
            results = {name: score(fp16, data, "all") for name, data in sets.items()}
            pooled = [e for r in results.values() for e in r["person_distance_rel_each"]]
            rows.append({"weights": str(path), "step": int(path.stem[4:]), "pooled": statistics.median(pooled),
                         **{name: r["person_distance_rel"] for name, r in results.items()},
                         **{f"{name}_people_iou": r["people_iou"] for name, r in results.items()}})
            print(f"step {rows[-1]['step']}: person distance error pooled {100 * rows[-1]['pooled']:.2f} %, "
                  + ", ".join(f"{name} {100 * rows[-1][name]:.2f} %" for name in sets))
    chosen = min(rows, key=lambda row: row["pooled"])
    write_text(args.run / "steps" / "choice.json", json.dumps({"chosen": chosen, "steps": rows}, indent=2) + "\n")
    print(f"chosen: {chosen['weights']}")


if __name__ == "__main__":
    main()
