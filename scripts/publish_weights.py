"""Publish a training run's weights into the repository, as every sitting must before it ends.

    python scripts/publish_weights.py runs/v11-hdesnet [--candidate best|last|WEIGHTS] [--latest-only | --report-only]

- checkpoints/hdesnet_latest_fp32.safetensors: RUN/last.pt as fp32 weights, always but with --report-only (overwritten in
  place), with the run's progress: a fresh machine continues the run with `hdes train --resume` from
  it, or starts the next stage with `--init`. --latest-only writes these alone, for a run that is
  still training when a sitting ends.
- --report-only judges the candidate as below and prints the verdict, writing nothing: a seed that is
  reported alone, where the candidate is the average of several (scripts/average_weights.py).
- src/hdes/weights/hdesnet_cad60.safetensors (the default shipped fp16 weights; --ship-to another
  shipped file): RUN/best.pt (or RUN/last.pt with --candidate last, or a weights file such as the
  step scripts/choose_step.py chose), only if it passes the selection rule against the committed
  weights it would replace (the --ship-to file; a new file, against the default weights). Both are scored on the same frames with `hdes eval`'s code, so each person is scored
  twice (for weights of another input size: over the frames where both list as many people, at
  most 1 % of them left out), and a bootstrap over the people (pairs kept together) gives a 95 % interval of the
  difference of the median person distance errors (`hdes.metrics.paired_median_difference`), whole
  scenes resampled (since sitting 14: the EPFL-like frames hold 1-5 people each, who are not
  independent samples). The candidate ships if
  1. over the people of all selection sets pooled, the interval lies wholly below zero;
  2. on no set does its own interval lie wholly above zero;
  3. its People IoU is at most 1 point lower on any set.
  The selection sets: 1600 fresh CAD-60-like, 1600 EPFL-like and 1600 robot-camera scenes at native
  resolution, one scene per frame. Since sitting 21 they are seeds 8103, 8104 and 8105, rendered new
  before any weights were scored on them: the shipped stage 18 had been chosen on the sets of seeds
  8100-8102 (sittings 13-20; the robot set since sitting 16), so its score there was optimistic
  against every later candidate. Since sitting 22 their people have WHO-calibrated bodies
  (`hdes data synth --body-heights who`: real adults' heights; the same scenes otherwise). The
  uniform-bodied twins and the worn sets are still scored and printed where they are on this
  machine, but no longer decide. The model card's test sets use seeds 9000+, so they never
  choose the weights.
  RUN's own validation split is scored and printed too, but does not decide.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
from collections import Counter
from pathlib import Path

import torch

from hdes.data.format import read_index
from hdes.data.synth.generator import SynthConfig, generate
from hdes.deploy.predictor import default_model_path
from hdes.engine.checkpoint import CheckpointError, load_checkpoint, save_weights
from hdes.engine.config import TrainConfig
from hdes.engine.evaluate import run_evaluation
from hdes.metrics import paired_median_difference

LATEST = Path("checkpoints/hdesnet_latest_fp32.safetensors")
SCORES = Path("runs/scores")
#: the sets that decide (since sitting 22 their people have WHO-calibrated bodies, as real people do)
SELECTION = {"cad60": SynthConfig(preset="cad60", frames=1600, seed=8103, sequence_length=1, body_heights="who"),
             "epfl": SynthConfig(preset="epfl", frames=1600, seed=8104, sequence_length=1, body_heights="who"),
             "robot": SynthConfig(preset="robot", frames=1600, seed=8105, sequence_length=1, body_heights="who")}
#: reported only: the same scenes with the bodies drawn uniformly (sitting 21's selection sets), and the
#: worn sets of seeds 8100-8102, on which stage 18 was chosen
REPORTED_SELECTION = [Path(f"runs/selection1600-{name}-{synth.seed}") for name, synth in SELECTION.items()] + [
    Path(f"runs/selection1600-{name}-scenes") for name in SELECTION]
IOU_DROP_ALLOWED = 0.01  # People IoU, as a fraction
#: the share of a set's people that may go unpaired: frames where weights of another input size list
#: another number of people (sitting 31, 240x320 against 120x160: 24 of 4708 EPFL-like people)
UNPAIRED_ALLOWED = 0.01


def weights_digest(weights: Path) -> bytes:
    """The bytes that decide a weights file's scores: its tensors by name and its config. Not the file's
    own bytes: safetensors writes the metadata in another order each time."""
    checkpoint = load_checkpoint(weights, keep_dtype=True)
    return b"".join(name.encode() + tensor.numpy().tobytes() for name, tensor in sorted(checkpoint["model"].items())
                    ) + json.dumps(checkpoint["config"], sort_keys=True).encode()


def score(weights: Path, data: Path, split: str) -> dict:
    """`hdes eval`'s results of `weights` on DATA's `split`, kept in runs/scores/ under the hashes of the
    weights and the index: a rerun, or the next stage against the same committed weights, reuses them."""
    key = hashlib.sha1(weights_digest(weights) + (Path(data) / "index.jsonl").read_bytes() + split.encode()
                       + b"with each person's frame, weights by their tensors")  # older keys hashed the file
    out = SCORES / f"{key.hexdigest()}.json"
    if not out.is_file():
        run_evaluation(weights, data, split=split, json_out=out, per_person=True)
    return json.loads(out.read_text())


def paired_line(label: str, new: list[float], old: list[float], scenes: list[str]) -> tuple[float, float]:
    """Print the paired difference (candidate - committed) of the median person distance error, each
    person's relative error in `new` and `old` (N,) and the scene each is in (N,); returns its 95 %
    interval (low, high) as fractions, scenes resampled."""
    difference, low, high = paired_median_difference(new, old, groups=scenes)
    print(f"paired: candidate - committed person distance error {100 * difference:+.2f} points "
          f"(95 % bootstrap interval {100 * low:+.2f} to {100 * high:+.2f}, {len(set(scenes))} scenes "
          f"resampled) over {len(new)} people on {label}")
    return low, high


def person_scenes(data: Path, frames: list[str]) -> list[str]:
    """The scene (DATA's sequence) of each frame in `frames`, in its order."""
    sequence = {record.frame: f"{data}/{record.sequence}" for record in read_index(data)}
    return [sequence[frame] for frame in frames]


def paired_people(new: dict, old: dict) -> tuple[list[float], list[float], list[str], int]:
    """The people two scorings of one set both list: each one's relative distance error in `new` and
    `old` and its frame, over the frames where both list as many people, and how many people the
    other frames held (the larger count of the two). Weights of another input size score the labels
    at their own size, where the smallest people can vanish; weights of one size drop nobody."""
    listed = Counter(old["person_frame_each"])
    kept = {frame for frame, count in Counter(new["person_frame_each"]).items() if listed[frame] == count}

    def kept_people(results: dict) -> list[tuple[float, str]]:
        return [(error, frame) for error, frame in zip(results["person_distance_rel_each"], results["person_frame_each"])
                if frame in kept]

    new_people, old_people = kept_people(new), kept_people(old)
    frames = [frame for _, frame in new_people]
    if frames != [frame for _, frame in old_people]:
        raise ValueError("the two scorings list the frames in different orders")
    dropped = max(len(new["person_frame_each"]), len(old["person_frame_each"])) - len(frames)
    return [error for error, _ in new_people], [error for error, _ in old_people], frames, dropped


def scene_set_folder(kind: str, name: str, synth: SynthConfig) -> Path:
    """Where a set of fresh scenes used for choosing is rendered, e.g. runs/selection1600-cad60-8103-who
    (without -who for the bodies drawn uniformly)."""
    return Path(f"runs/{kind}{synth.frames}-{name}-{synth.seed}{synth.folder_suffix}")


def judged_against(ship_to: Path) -> Path:
    """The committed weights a candidate for `ship_to` must beat: the file it would replace, or the
    default weights for a new file."""
    return ship_to if ship_to.is_file() else default_model_path()


def judge(candidate: Path, committed: Path, validation: tuple[Path, str] | None = None) -> list[str]:
    """Score the fp16 weights file `candidate` against the `committed` shipped weights on the selection
    sets (rendered where missing) and, reported only, on `validation` (a data folder and its split) and
    the worn selection sets; print each set's lines and return the rule's reasons to keep the committed
    weights (none: it ships)."""
    reasons = []
    pooled = {"candidate": [], "committed": [], "scenes": []}
    sets = []
    reported = ([validation] if validation is not None else []) + [(data, "all") for data in REPORTED_SELECTION]
    for data, split in reported:
        if (data / "index.jsonl").is_file():  # absent on a fresh machine that did not train the run
            sets.append((f"{data} ({split}, reported only)", data, split, False))
        else:
            print(f"{data}: not on this machine; its scores (reported only) are skipped")
    for name, synth in SELECTION.items():
        selection = scene_set_folder("selection", name, synth)
        generate(synth, selection, workers=2)
        sets.append((str(selection), selection, "all", True))
    for label, data, split, decides in sets:
        new, old = score(candidate, data, split), score(committed, data, split)
        for name, results in (("committed", old), ("candidate", new)):
            print(f"{name}: person distance error {results['person_distance_rel']:.4f}, "
                  f"People IoU {results['people_iou']:.4f}, RMSE {results['rmse']:.4f} m on {label}")
        new_each, old_each, frames, dropped = paired_people(new, old)
        if dropped > UNPAIRED_ALLOWED * (len(new_each) + dropped):
            raise SystemExit(f"{label}: the two scorings list different people in frames holding {dropped}; "
                             f"delete {SCORES} and rerun")
        if dropped:
            print(f"{dropped} people left out on {label}: their frames list another number of people in the other scoring")
        scenes = person_scenes(data, frames)
        low, _ = paired_line(label, new_each, old_each, scenes)
        if not decides:
            continue
        pooled["candidate"].extend(new_each)
        pooled["committed"].extend(old_each)
        pooled["scenes"].extend(scenes)
        if low > 0:
            reasons.append(f"its person distance error is worse on {label} (interval wholly above 0)")
        if new["people_iou"] < old["people_iou"] - IOU_DROP_ALLOWED:
            reasons.append(f"its People IoU is more than {100 * IOU_DROP_ALLOWED:.0f} point lower on {label}")
    _, high = paired_line("all selection sets pooled", pooled["candidate"], pooled["committed"], pooled["scenes"])
    if high >= 0:
        reasons.append("over all selection sets pooled, its interval does not lie wholly below 0")
    return reasons


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--candidate", default="best",
                        help="best (RUN/best.pt), last (RUN/last.pt) or a weights file, e.g. RUN/steps/step1000.safetensors")
    parser.add_argument("--ship-to", type=Path, default=default_model_path(),
                        help="where a candidate that passes is written, and what it is judged against where "
                             "that file exists (default: the default shipped weights; another file of "
                             "hdes.deploy.predictor.SHIPPED_WEIGHTS ships it beside them)")
    only = parser.add_mutually_exclusive_group()
    only.add_argument("--latest-only", action="store_true",
                      help=f"write {LATEST} alone; judge nothing (a run still training)")
    only.add_argument("--report-only", action="store_true",
                      help="judge the candidate and print the verdict, writing nothing (e.g. one seed of a "
                           "recipe whose candidate is the average of several)")
    args = parser.parse_args()
    try:
        if not args.report_only:
            save_weights(LATEST, load_checkpoint(args.run / "last.pt"), dtype=torch.float32)
            print(f"wrote {LATEST}")
        if args.latest_only:
            return
        chosen = load_checkpoint(args.run / f"{args.candidate}.pt" if args.candidate in ("best", "last")
                                 else Path(args.candidate))
    except CheckpointError as error:
        raise SystemExit(f"publish_weights: {error}") from None
    config = TrainConfig.from_dict(chosen["config"])
    with tempfile.TemporaryDirectory() as tmp:
        candidate = Path(tmp) / "candidate.safetensors"
        save_weights(candidate, chosen)  # fp16, scored as it would ship
        committed = judged_against(args.ship_to)
        print(f"judged against {committed}")
        reasons = judge(candidate, committed, (Path(config.data), config.val_split))
    if reasons:
        print("the committed weights stay: " + "; ".join(reasons))
    elif args.report_only:
        print("it passes the selection rule (--report-only: nothing written)")
    else:
        save_weights(args.ship_to, chosen)
        print(f"wrote {args.ship_to} (step {chosen.get('global_step')})")


if __name__ == "__main__":
    main()
