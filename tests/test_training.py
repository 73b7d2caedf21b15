"""hdes train / hdes eval end to end on tiny synthetic data: learning, resume, DDP, evaluation."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from hdes.cli import main
from hdes.data.format import read_index
from hdes.data.synth.generator import SynthConfig, generate
from hdes.engine.checkpoint import model_from_checkpoint
from hdes.engine.config import TrainConfig, resolve_recipe
from hdes.engine.evaluate import MirrorAveraged, run_evaluation
from hdes.engine.trainer import train

TINY_MODEL = {"width_mult": 0.25, "channels": 16}


@pytest.fixture(scope="module")
def synth_set(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "cad60"
    generate(SynthConfig(frames=24, seed=1, width=80, height=64, sequence_length=4), out, progress=False)
    return out


def config(data: Path, out: Path, **overrides) -> TrainConfig:
    fields = dict(data=str(data), out=str(out), model="hdesnet", model_options=TINY_MODEL,
                  recipe=resolve_recipe("quick", epochs=3, batch_size=4, lr=3e-3), workers=0,
                  ckpt_every_steps=2, device="cpu")
    fields.update(overrides)
    return TrainConfig(**fields)


def losses(run: Path) -> list[float]:
    with open(run / "log.csv") as f:
        return [float(r["loss"]) for r in csv.DictReader(f) if r["kind"] == "train"]


def test_tiny_run_learns_and_writes_checkpoints(synth_set, tmp_path):
    result = train(config(synth_set, tmp_path / "run", recipe=resolve_recipe("quick", epochs=6, batch_size=4,
                                                                             lr=3e-3)), progress=False)
    history = losses(tmp_path / "run")
    assert len(history) == 6 * (20 // 4)
    assert sum(history[-5:]) / 5 < 0.7 * sum(history[:5]) / 5
    for name in ("last.pt", "best.pt", "config.json", "log.csv"):
        assert (tmp_path / "run" / name).exists()
    assert result.results["images"] == 4 and result.results["rmse"] is not None
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["recipe"]["epochs"] == 6 and saved["model_options"] == TINY_MODEL


def test_kept_validated_steps_hold_the_weights_of_their_step(synth_set, tmp_path):
    result = train(config(synth_set, tmp_path / "run", recipe=resolve_recipe("quick", epochs=2, batch_size=4, lr=3e-3),
                          val_every_steps=3, keep_validated=True), progress=False)
    kept = sorted(p.name for p in (tmp_path / "run" / "steps").glob("*.safetensors"))
    assert kept == ["step10.safetensors", "step3.safetensors", "step5.safetensors", "step6.safetensors",
                    "step9.safetensors"]  # every 3 steps within an epoch, and each epoch's end (5 batches each)
    last, _ = model_from_checkpoint(tmp_path / "run" / "steps" / "step10.safetensors")
    for name, tensor in result.model.state_dict().items():
        assert torch.equal(last.state_dict()[name], tensor), name
    first, _ = model_from_checkpoint(tmp_path / "run" / "steps" / "step3.safetensors")
    assert not all(torch.equal(first.state_dict()[n], t) for n, t in result.model.state_dict().items())


def test_existing_run_is_not_overwritten(synth_set, tmp_path, capsys):
    args = ["train", "--data", str(synth_set), "--out", str(tmp_path / "run"), "--width-mult", "0.25",
            "--epochs", "1", "--batch-size", "4", "--workers", "0", "--max-steps", "1"]
    assert main(args) == 0
    assert main(args) == 2
    assert "holds a run already; continue it with --resume" in capsys.readouterr().err


@pytest.mark.slow
def test_killed_run_resumes_to_identical_weights(synth_set, tmp_path):
    reference = train(config(synth_set, tmp_path / "reference"), progress=False).model.state_dict()
    run = tmp_path / "killed"
    config(synth_set, run).save(tmp_path / "killed.json")
    code = ("import json,sys; from hdes.engine.config import TrainConfig; from hdes.engine.trainer import train; "
            "c=TrainConfig.from_dict(json.load(open(sys.argv[1]))); train(c, progress=False)")
    process = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "killed.json")], start_new_session=True)
    deadline = time.time() + 120
    step = 0
    while time.time() < deadline and step < 7:
        if (run / "last.pt").exists():
            try:
                step = torch.load(run / "last.pt", weights_only=True)["global_step"]
            except Exception:  # replaced while reading
                pass
        time.sleep(0.02)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert 7 <= step < 15, f"killed at step {step}; the run has 15"
    assert main(["train", "--resume", str(run)]) == 0
    resumed, _ = model_from_checkpoint(run / "last.pt")
    for key, value in reference.items():
        assert torch.equal(value, resumed.state_dict()[key]), key


@pytest.mark.slow
def test_ddp_two_processes_match_single_process(synth_set, tmp_path):
    steps = 3
    single = train(config(synth_set, tmp_path / "single", recipe=resolve_recipe("quick", epochs=1, batch_size=4,
                                                                                lr=1e-3)), progress=False,
                   stop_after_steps=steps)
    ddp = tmp_path / "ddp"
    config(synth_set, ddp, recipe=resolve_recipe("quick", epochs=1, batch_size=4, lr=1e-3)).save(
        tmp_path / "ddp.json")
    torchrun = Path(sys.executable).with_name("torchrun")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run([str(torchrun), "--nproc_per_node=2", "--master_port=29517",
                    str(Path(__file__).with_name("ddp_worker.py")), str(tmp_path / "ddp.json"), str(steps)],
                   check=True, env=env, timeout=300)
    rank0 = torch.load(ddp / "rank0.pt", weights_only=True)
    rank1 = torch.load(ddp / "rank1.pt", weights_only=True)
    for key in rank0:  # DDP keeps the replicas identical (BatchNorm running stats are per rank)
        if "running_" not in key and "num_batches" not in key:
            assert torch.equal(rank0[key], rank1[key]), key
    # same global batch of 4 (2 per rank): the mean loss agrees within 3 % (measured: < 1 %); per-rank BatchNorm
    # statistics over 2 instead of 4 images are the only difference (SyncBatchNorm needs CUDA)
    single_losses, ddp_losses = losses(tmp_path / "single"), losses(ddp)
    assert len(ddp_losses) == steps
    for a, b in zip(single_losses, ddp_losses):
        assert abs(a - b) < 0.03 * a
    assert single.global_step == steps


def test_eval_reproduces_the_metrics_module(synth_set, tmp_path, capsys):
    from hdes.data.dataset import RGBDPersonDataset
    from hdes.metrics import Evaluator

    train(config(synth_set, tmp_path / "run", recipe=resolve_recipe("quick", epochs=1, batch_size=4)),
          progress=False)
    assert main(["eval", "--ckpt", str(tmp_path / "run"), "--data", str(synth_set), "--json",
                 str(tmp_path / "eval.json"), "--figures", str(tmp_path / "fig"), "--workers", "0"]) == 0
    printed = capsys.readouterr().out
    assert "| RMSE (m) ↓ |" in printed and "People IoU" in printed
    assert main(["eval", "--ckpt", str(tmp_path / "run"), "--data", str(synth_set), "--json",
                 str(tmp_path / "eval_flip.json"), "--workers", "0", "--flip-average"]) == 0
    model, _ = model_from_checkpoint(tmp_path / "run" / "best.pt")
    model.eval()
    for name, net in (("eval.json", model), ("eval_flip.json", MirrorAveraged(model))):
        reported = json.loads((tmp_path / name).read_text())
        evaluator = Evaluator()
        with torch.no_grad():
            for item in RGBDPersonDataset(synth_set, "test"):
                evaluator.update(net(item["image"][None]), item["depth"][None], item["labels"][None])
        expected = evaluator.compute()
        for key in ("rmse", "mae", "absrel", "delta1", "people_iou", "miou", "person_rmse"):
            assert reported[key] == pytest.approx(expected[key], rel=1e-5, abs=1e-7), (name, key)
    assert json.loads((tmp_path / "eval_flip.json").read_text())["rmse"] != json.loads(
        (tmp_path / "eval.json").read_text())["rmse"]
    reported = json.loads((tmp_path / "eval.json").read_text())
    assert len(list((tmp_path / "fig").glob("*.png"))) == 4
    assert "person_distance_rel_each" not in reported  # only when asked for
    run_evaluation(tmp_path / "run" / "best.pt", synth_set, json_out=tmp_path / "each.json", workers=0, per_person=True)
    each = json.loads((tmp_path / "each.json").read_text())
    assert len(each["person_distance_rel_each"]) == len(each["person_frame_each"]) == each["people"] > 0
    assert set(each["person_frame_each"]) <= {record.frame for record in read_index(synth_set)}
    assert np.median(each["person_distance_rel_each"]) == pytest.approx(each["person_distance_rel"])


def test_bad_checkpoints_give_one_clear_error(synth_set, tmp_path, capsys):
    train(config(synth_set, tmp_path / "run", recipe=resolve_recipe("quick", epochs=1, batch_size=4)),
          progress=False)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes((tmp_path / "run" / "best.pt").read_bytes()[:1000])
    cases = [
        (["eval", "--ckpt", str(corrupt), "--data", str(synth_set)], "corrupt.pt: not a readable checkpoint"),
        (["train", "--data", str(synth_set), "--out", str(tmp_path / "a"), "--model", "fastdepth", "--init",
          str(tmp_path / "run" / "best.pt")], "holds a 'hdesnet' model, not 'fastdepth'"),
        (["train", "--data", str(synth_set), "--out", str(tmp_path / "b"), "--width-mult", "0.25",
          "-o", "channels=16", "--num-classes", "5", "--init", str(tmp_path / "run" / "best.pt")],
         "weights do not fit hdesnet"),
        (["eval", "--ckpt", str(tmp_path / "nothing.pt"), "--data", str(synth_set)], "no such checkpoint"),
    ]
    for args, message in cases:
        assert main(args) == 2, args
        errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
        assert len(errors) == 1 and message in errors[0], errors
    shutil.rmtree(tmp_path / "run")


COMMITTED_FP32 = Path(__file__).resolve().parent.parent / "checkpoints" / "hdesnet_latest_fp32.safetensors"


def test_a_stage_starts_from_the_committed_fp32_weights(synth_set, tmp_path):
    """The next sitting (or a fresh machine) continues with --init from the committed fp32 weights."""
    from safetensors.torch import load_file

    from hdes.engine.distributed import setup
    from hdes.engine.trainer import restore

    from hdes.engine.checkpoint import load_checkpoint

    committed = load_file(str(COMMITTED_FP32))
    assert all(v.dtype in (torch.float32, torch.int64) for v in committed.values())
    options = load_checkpoint(COMMITTED_FP32)["config"]["model_options"]  # the committed stage's (refine since stage 7)
    stage = config(synth_set, tmp_path / "stage", model_options=options, resize=(64, 80), init=str(COMMITTED_FP32),
                   canonical_focal_ratio=0.809375, depth_loss="silog", person_depth_weight=2.0,
                   recipe=resolve_recipe("finetune", epochs=1, batch_size=4))
    state = restore(stage, setup("cpu"), None, steps_per_epoch=5)
    for name, value in state.model.state_dict().items():
        assert torch.equal(value, committed[name]), name
    assert main(["train", "--data", str(synth_set), "--out", str(tmp_path / "cli"), "--init", str(COMMITTED_FP32),
                 *[arg for key, value in options.items() for arg in ("--model-option", f"{key}={str(value).lower()}")],
                 "--recipe", "finetune", "--batch-size", "4", "--resize", "64x80", "--workers", "0",
                 "--depth-loss", "silog", "--canonical-focal-ratio", "0.809375", "--max-steps", "2"]) == 0
    assert len(losses(tmp_path / "cli")) == 2


def test_a_run_continues_from_its_fp32_weights_on_a_machine_without_its_folder(synth_set, tmp_path, capsys):
    """What a fresh machine does with the committed fp32 weights of a stage that had not finished."""
    from hdes.engine.checkpoint import save_weights
    from hdes.engine.logger import read_log

    recipe = resolve_recipe("quick", epochs=2, batch_size=4, lr=3e-3)
    train(config(synth_set, tmp_path / "reference", recipe=recipe), progress=False, stop_after_steps=7)
    run = tmp_path / "run"
    train(config(synth_set, run, recipe=recipe), progress=False, stop_after_steps=4)
    last = torch.load(run / "last.pt", weights_only=True)
    fp32, fp16 = tmp_path / "latest_fp32.safetensors", tmp_path / "shipped_fp16.safetensors"
    save_weights(fp32, last, dtype=torch.float32)
    save_weights(fp16, last)
    assert main(["train", "--resume", str(fp32)]) == 2  # the run's folder is still there
    assert f"{run}: holds a run already; continue it with --resume {run}" in capsys.readouterr().err
    shutil.rmtree(run)
    assert main(["train", "--resume", str(fp16)]) == 2
    assert "reduced-precision weights cannot continue a run" in capsys.readouterr().err
    assert main(["train", "--resume", str(fp32), "--max-steps", "7"]) == 0
    continued = torch.load(run / "last.pt", weights_only=True)
    assert continued["global_step"] == 7 and (continued["epoch"], continued["step_in_epoch"]) == (1, 2)
    rows = [r for r in read_log(run / "log.csv") if r["kind"] == "train"]
    reference = {r["step"]: r["lr"] for r in read_log(tmp_path / "reference" / "log.csv") if r["kind"] == "train"}
    assert [r["step"] for r in rows] == ["5", "6", "7"]
    assert [r["lr"] for r in rows] == [reference[step] for step in ("5", "6", "7")]  # the schedule went on


def test_weights_without_progress_cannot_continue_a_run(tmp_path, capsys):
    from hdes.engine.checkpoint import save_weights

    weights = tmp_path / "init_only.safetensors"
    save_weights(weights, {"model": {"w": torch.zeros(2)}, "config": config(tmp_path, tmp_path / "run").to_dict()},
                 dtype=torch.float32)
    assert main(["train", "--resume", str(weights)]) == 2
    assert f"{weights}: holds no training progress" in capsys.readouterr().err and not (tmp_path / "run").exists()


@pytest.mark.parametrize("schedule", ["step", "cosine", "onecycle"])
def test_schedules_start_and_end_where_they_should(schedule):
    from hdes.engine.trainer import lr_factor

    cfg = config(Path("."), Path("."), recipe=resolve_recipe("quick", epochs=4, lr_step_epochs=2, lr_gamma=0.5,
                                                            schedule=schedule))
    factors = [lr_factor(cfg, step, steps_per_epoch=10) for step in range(40)]
    assert factors[-1] < 0.6
    if schedule == "onecycle":
        assert factors[0] < 0.1 and max(factors) == pytest.approx(1.0, abs=0.05)
    else:
        assert factors[0] == 1.0
    if schedule == "step":
        assert factors[19] == 1.0 and factors[20] == 0.5


def test_a_fresh_run_clears_the_logs_of_one_that_died_before_its_first_checkpoint(synth_set, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "config.json").write_text('{"seed": 99}')
    (out / "log.csv").write_text("kind,epoch,step,loss\ntrain,0,1,123.0\ntrain,0,2,456.0\n")
    (out / "tensorboard").mkdir()
    (out / "tensorboard" / "events.out.tfevents.0").write_text("old")
    train(config(synth_set, out, recipe=resolve_recipe("quick", epochs=1, batch_size=4)), progress=False,
          stop_after_steps=1)
    printed = capsys.readouterr()
    assert "removing the logs of a run that stopped before its first checkpoint" in printed.out + printed.err
    assert losses(out) != [123.0, 456.0] and len(losses(out)) == 1
    assert json.loads((out / "config.json").read_text())["seed"] == 0
    assert not (out / "tensorboard" / "events.out.tfevents.0").exists()


@pytest.mark.parametrize("options, message", [
    ({"zoom_in": 1.5}, "--zoom-in 1.5 must be a share"),
    ({"zoom_in_min_ratio": 0.0}, "--zoom-in-min-ratio 0.0 must be in"),
    ({"frame_cache_size": (96, 128)}, "--frame-cache-size needs --frame-cache"),
])
def test_zoom_in_and_cache_size_options_are_checked(tmp_path, options, message):
    with pytest.raises(ValueError, match=message):
        config(tmp_path, tmp_path / "run", **options)


def test_mixed_data_trains_on_every_train_split_and_validates_on_the_first(synth_set, tmp_path):
    """...reading every set from its frame cache at the training size."""
    from hdes.data.frame_cache import cache_folder

    other = tmp_path / "epfl"
    generate(SynthConfig(preset="epfl", frames=12, seed=2, width=96, height=72), other, progress=False)
    run = tmp_path / "run"
    assert main(["train", "--data", str(synth_set), "--mix-data", str(other), "--out", str(run),
                 "--width-mult", "0.25", "--epochs", "1", "--batch-size", "4", "--resize", "64x80",
                 "--frame-cache", "--workers", "0", "--device", "cpu"]) == 0
    assert all((cache_folder(root, (64, 80)) / "meta.json").is_file() for root in (synth_set, other))
    with pytest.raises(ValueError, match="--frame-cache needs --resize"):
        config(synth_set, run, frame_cache=True)
    from hdes.data.format import read_split

    train_frames = len(read_split(synth_set, "train")) + len(read_split(other, "train"))
    assert len(losses(run)) == train_frames // 4 > len(read_split(synth_set, "train")) // 4
    assert json.loads((run / "config.json").read_text())["mix_data"] == [str(other)]
    from hdes.engine.trainer import resume_config

    assert resume_config(run).mix_data == (str(other),)
