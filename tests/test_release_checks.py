"""The release checks of the scripts that judge a stage: tracking_check, speed_path_check, average_weights, choose_step, publish_weights."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPOSITORY, load_script

SCRIPT = REPOSITORY / "scripts" / "tracking_check.py"
tracking_check = load_script("scripts/tracking_check.py")


def _result(switches: float, fused_smoothed: float) -> dict:
    return {"id_switches_per_100": switches, "median_abs_rel": {"fused_smoothed": fused_smoothed}}


@pytest.mark.parametrize("candidate, committed, fails", [
    (_result(0.75, 0.0405), _result(0.75, 0.0405), []),  # the same: passes
    (_result(1.0, 0.0400), _result(0.2, 0.0405), []),  # more switches, still within the target
    (_result(2.55, 0.0434), _result(0.75, 0.0405), ["ID switches", "distance error"]),  # stage 17
    (_result(1.5, 0.0400), _result(2.0, 0.0420), []),  # above the target, but fewer than the committed
    (_result(0.5, 0.0416), _result(0.5, 0.0405), ["distance error"]),  # 0.11 points worse
    (_result(0.5, 0.0414), _result(0.5, 0.0405), []),  # 0.09 points worse: within the margin
])
def test_which_candidates_are_held_back(candidate, committed, fails):
    reasons = tracking_check.reasons_to_hold_back(candidate, committed)
    assert len(reasons) == len(fails) and all(word in reason for word, reason in zip(fails, reasons))


def test_the_command_exits_non_zero_with_one_line(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"all": _result(0.5, 0.04)}))
    ok = subprocess.run([sys.executable, SCRIPT, good, good], capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.strip() == "tracking check passes"
    missing = subprocess.run([sys.executable, SCRIPT, tmp_path / "none.json", good], capture_output=True, text=True)
    assert missing.returncode == 1 and "none.json" in missing.stderr and "Traceback" not in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("speed, full, passes", [(0.0728, 0.0784, True), (0.0880, 0.0784, True), (0.0890, 0.0784, False)])
def test_the_speed_path_check(tmp_path, speed, full, passes):
    result = tmp_path / "person_statistic.json"
    result.write_text(json.dumps({"statistics": {"shipped: reported": {"median_abs_rel": speed},
                                                 "shipped: frame size": {"median_abs_rel": full}}}))
    run = subprocess.run([sys.executable, SCRIPT.with_name("speed_path_check.py"), result], capture_output=True, text=True)
    assert (run.returncode == 0) == passes
    assert len((run.stdout + run.stderr).strip().splitlines()) == 1


def _weights(path: Path, **tensors) -> Path:
    from hdes.engine.checkpoint import save_weights
    save_weights(path, {"model": tensors, "config": {"model": "hdesnet"}}, dtype=None)
    return path


def test_averaged_weights_are_the_mean_of_the_floats(tmp_path):
    import torch
    from hdes.engine.checkpoint import CheckpointError, load_checkpoint, progress_of
    average_weights = load_script("scripts/average_weights.py")
    a = _weights(tmp_path / "a.safetensors", w=torch.tensor([1.0, 2.0]), steps=torch.tensor(3))
    b = _weights(tmp_path / "b.safetensors", w=torch.tensor([3.0, 6.0]), steps=torch.tensor(5))
    last_step = {**load_checkpoint(b), "epoch": 1, "step_in_epoch": 0, "global_step": 9, "best": 0.1,
                 "scheduler": {}}  # as a run's last.pt holds them
    averaged = average_weights.average([load_checkpoint(a), last_step])
    assert torch.equal(averaged["model"]["w"], torch.tensor([2.0, 4.0])) and averaged["model"]["steps"].item() == 5
    assert progress_of(averaged) is None  # an average continues no run
    other = _weights(tmp_path / "other.safetensors", w=torch.zeros(3), steps=torch.tensor(5))
    with pytest.raises(CheckpointError, match="other.safetensors"):
        average_weights.average([load_checkpoint(other), load_checkpoint(a)])
    run = subprocess.run([sys.executable, SCRIPT.with_name("average_weights.py"), other, a],
                         capture_output=True, text=True)
    assert run.returncode == 1 and "other.safetensors" in run.stderr and "Traceback" not in run.stderr


def test_batch_norm_statistics_are_recomputed_on_the_runs_training_frames(tmp_path):
    import torch
    from conftest import write_tiny_dataset
    from hdes.engine.config import TrainConfig, resolve_recipe
    from hdes.models import build
    average_weights = load_script("scripts/average_weights.py")
    data = write_tiny_dataset(tmp_path / "data", frames=12)
    config = TrainConfig(data=str(data), out=str(tmp_path / "run"), model="hdesnet",
                         model_options={"width_mult": 0.25, "channels": 16}, workers=0, device="cpu",
                         recipe=resolve_recipe("quick", epochs=1, batch_size=2))
    state = build("hdesnet", **config.model_options).state_dict()
    recomputed = average_weights.reestimate_batch_norm({"model": state, "config": config.to_dict(), "results": {}},
                                                       frames=4)["model"]
    means = [k for k in state if k.endswith("running_mean")]
    assert means and all(not torch.equal(recomputed[k], state[k]) for k in means)  # fresh statistics: not zeros
    assert all(recomputed[k.replace("running_mean", "num_batches_tracked")].item() == 2 for k in means)  # 4 frames
    assert all(torch.equal(recomputed[k], v) for k, v in state.items() if "running_" not in k and "num_batches" not in k)


def test_scores_are_kept_under_the_weights_not_the_file_bytes(tmp_path):
    """safetensors writes its metadata in another order each time: the same weights must find their scores."""
    import json
    import struct

    import torch
    publish_weights = load_script("scripts/publish_weights.py")
    a, b = _weights(tmp_path / "a.safetensors", w=torch.tensor([1.0, 2.0])), tmp_path / "b.safetensors"
    raw = a.read_bytes()
    size = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + size])
    header["__metadata__"] = dict(reversed(header["__metadata__"].items()))  # the keys in another order
    text = json.dumps(header, separators=(",", ":")).encode().ljust(size)  # padded with spaces, as safetensors does
    b.write_bytes(raw[:8] + text + raw[8 + size:])
    other = _weights(tmp_path / "other.safetensors", w=torch.tensor([1.0, 2.5]))
    assert a.read_bytes() != b.read_bytes()
    assert publish_weights.weights_digest(a) == publish_weights.weights_digest(b)
    assert publish_weights.weights_digest(a) != publish_weights.weights_digest(other)


def test_latest_only_writes_the_fp32_weights_with_the_runs_progress_and_judges_nothing(tmp_path):
    import torch

    from hdes.engine.checkpoint import load_checkpoint, progress_of, save_checkpoint
    save_checkpoint(tmp_path / "run" / "last.pt", {"model": {"w": torch.tensor([1.0, 2.0], dtype=torch.float64)},
                                                  "config": {"model": "hdesnet"}, "epoch": 0, "step_in_epoch": 9,
                                                  "global_step": 9, "best": 0.1, "scheduler": {}})

    def publish_latest():
        return subprocess.run([sys.executable, SCRIPT.with_name("publish_weights.py"), "run", "--latest-only"],
                              cwd=tmp_path, capture_output=True, text=True)

    run = publish_latest()
    assert run.returncode == 0, run.stderr
    latest = load_checkpoint(tmp_path / "checkpoints" / "hdesnet_latest_fp32.safetensors")
    assert latest["model"]["w"].dtype == torch.float32 and progress_of(latest)["global_step"] == 9
    assert not (tmp_path / "runs").exists()  # no selection set was rendered, nothing was judged
    (tmp_path / "run" / "last.pt").write_bytes(b"truncated")
    run = publish_latest()
    assert run.returncode == 1 and "last.pt" in run.stderr and "Traceback" not in run.stderr


@pytest.mark.parametrize("reasons", [[], ["its person distance error is worse"]])
def test_report_only_judges_and_writes_nothing(tmp_path, monkeypatch, capsys, reasons):
    import torch

    from hdes.engine.checkpoint import save_checkpoint
    from hdes.engine.config import TrainConfig
    publish_weights = load_script("scripts/publish_weights.py")
    save_checkpoint(tmp_path / "run" / "last.pt", {"model": {"w": torch.tensor([1.0, 2.0])},
                                                  "config": TrainConfig(data="data").to_dict(), "global_step": 9})
    judged = []
    monkeypatch.setattr(publish_weights, "judge", lambda *args: judged.append(args) or reasons)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", ["publish_weights.py", "run", "--candidate", "last", "--report-only",
                                      "--ship-to", "shipped.safetensors"])
    publish_weights.main()
    assert len(judged) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no latest weights, nothing shipped
    assert ("nothing written" in capsys.readouterr().out) == (not reasons)


def test_a_candidate_is_judged_against_the_file_it_would_replace(tmp_path):
    import torch

    from hdes.deploy.predictor import default_model_path

    publish_weights = load_script("scripts/publish_weights.py")
    opt_in = tmp_path / "hdesnet_cad60_240x320.safetensors"
    assert publish_weights.judged_against(opt_in) == default_model_path()  # a new file: against the default
    _weights(opt_in, w=torch.tensor([1.0]))
    assert publish_weights.judged_against(opt_in) == opt_in


def test_the_kept_steps_are_taken_in_the_order_of_their_step(tmp_path):
    choose_step = load_script("scripts/choose_step.py")
    steps = tmp_path / "steps"
    steps.mkdir()
    for name in ("step1000.safetensors", "step250.safetensors", "step1687.safetensors", "step500.tmp",
                 ".step750.safetensors.x.tmp"):
        (steps / name).touch()
    assert [p.name for p in choose_step.step_files(tmp_path)] == [
        "step250.safetensors", "step1000.safetensors", "step1687.safetensors"]
    with pytest.raises(SystemExit, match="--keep-validated"):
        choose_step.step_files(tmp_path / "elsewhere")


def _scored(*people: tuple[float, str]) -> dict:
    return {"person_distance_rel_each": [error for error, _ in people], "person_frame_each": [frame for _, frame in people]}


@pytest.mark.parametrize("new, old, paired, dropped", [
    # the same input size: every person pairs with itself
    (_scored((0.1, "a"), (0.2, "a"), (0.3, "b")), _scored((0.4, "a"), (0.5, "a"), (0.6, "b")),
     ([0.1, 0.2, 0.3], [0.4, 0.5, 0.6], ["a", "a", "b"]), 0),
    # a larger input lists a small person the other lost in frame a: frame a's people are left out
    (_scored((0.1, "a"), (0.2, "a"), (0.3, "b")), _scored((0.4, "a"), (0.6, "b")), ([0.3], [0.6], ["b"]), 2),
    # a frame only one scoring lists
    (_scored((0.1, "a"), (0.3, "b")), _scored((0.6, "b")), ([0.3], [0.6], ["b"]), 1),
])
def test_judge_pairs_the_people_both_scorings_list(new, old, paired, dropped):
    publish_weights = load_script("scripts/publish_weights.py")
    *lists, left_out = publish_weights.paired_people(new, old)
    assert tuple(lists) == paired and left_out == dropped
