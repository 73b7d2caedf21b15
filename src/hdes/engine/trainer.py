"""`hdes train`: the training loop. Resumable to the step, deterministic for a seed, DDP-ready.

Laid out as torchvision's references: `restore` builds (or reloads) everything before the loop,
`train_one_epoch` runs the steps, `validate_and_checkpoint` scores the model and writes
RUN/last.pt and RUN/best.pt.
"""

from __future__ import annotations

import math
import shutil
import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import ConcatDataset, DataLoader
from tqdm import tqdm

from ..data.composite import CompositeConfig, PhotoCompositor
from ..data.dataset import RGBDPersonDataset
from ..data.transforms import Transform, TransformConfig
from ..losses import LossConfig, total_loss
from ..models import build
from .checkpoint import (CheckpointError, load_checkpoint, load_weights, progress_of, restore_rng, rng_state,
                         save_checkpoint, save_weights)
from .config import VAL_METRICS, TrainConfig
from .data import AugmentedDataset, EpochSampler
from .distributed import Runtime, mean_across, setup
from .evaluate import evaluate
from .logger import RunLogger

#: files a run writes besides checkpoints; a run that died before its first checkpoint leaves them
RUN_FILES = ("config.json", "log.csv", "tensorboard")


def _optimizer(model: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    r = config.recipe
    if r.optimizer == "sgd":
        return torch.optim.SGD(model.parameters(), lr=r.lr, momentum=r.momentum, weight_decay=r.weight_decay)
    kind = torch.optim.AdamW if r.optimizer == "adamw" else torch.optim.Adam
    return kind(model.parameters(), lr=r.lr, betas=(r.momentum, 0.999), weight_decay=r.weight_decay)


def lr_factor(config: TrainConfig, step: int, steps_per_epoch: int) -> float:
    """The learning rate at global `step` as a multiple of the recipe's lr."""
    r = config.recipe
    total = max(1, r.epochs * steps_per_epoch)
    if r.schedule == "step":
        return r.lr_gamma ** (step // max(1, r.lr_step_epochs * steps_per_epoch))
    if r.schedule == "cosine":
        return 0.5 * (1 + math.cos(math.pi * min(step, total) / total))
    warmup = max(1, int(0.05 * total))  # onecycle: linear warm-up from lr/25, then cosine to lr/1e4
    if step < warmup:
        return 0.04 + 0.96 * step / warmup
    t = min(1.0, (step - warmup) / max(1, total - warmup))
    return 1e-4 + (1 - 1e-4) * 0.5 * (1 + math.cos(math.pi * t))


def _autocast(config: TrainConfig, device: torch.device):
    if config.precision == "fp32":
        return nullcontext()
    if config.precision == "fp16" and device.type != "cuda":
        raise ValueError("--precision fp16 needs CUDA; use bf16 on the CPU")
    return torch.autocast(device.type, dtype=torch.bfloat16 if config.precision == "bf16" else torch.float16)


def _compositor(config: TrainConfig) -> PhotoCompositor | None:
    if not config.uses_photos:
        return None
    from ..data.real_photos import load_photos

    return PhotoCompositor(load_photos("train", max_side=480),
                           CompositeConfig(config.photo_negatives, config.photo_backgrounds, config.photo_textures))


def build_loaders(config: TrainConfig, runtime: Runtime) -> tuple[DataLoader, AugmentedDataset, EpochSampler, DataLoader]:
    """The training loader (with its dataset and sampler) and the validation loader of a run."""
    if config.recipe.batch_size % runtime.world:
        raise ValueError(f"--batch-size {config.recipe.batch_size} must be a multiple of the {runtime.world} processes")
    per_rank = config.recipe.batch_size // runtime.world
    geometry = dict(resize=config.resize, canonical_focal_ratio=config.canonical_focal_ratio)
    cache_size = (config.frame_cache_size or config.resize) if config.frame_cache else None
    train_set = AugmentedDataset(
        ConcatDataset([RGBDPersonDataset(root, "train", cache_size=cache_size)
                       for root in (config.data, *config.mix_data)]),
        Transform(TransformConfig(config.hflip, crop=config.crop, color_jitter=config.color_jitter,
                                  zoom_out=config.zoom_out, zoom_out_min_scale=config.zoom_out_min_scale,
                                  zoom_in=config.zoom_in, zoom_in_min_ratio=config.zoom_in_min_ratio, **geometry),
                  _compositor(config)), config.seed)
    if len(train_set) < config.recipe.batch_size:
        raise ValueError(f"{', '.join((config.data, *config.mix_data))}: {len(train_set)} training frames, fewer than --batch-size "
                         f"{config.recipe.batch_size}")
    sampler = EpochSampler(len(train_set), per_rank, seed=config.seed, rank=runtime.rank, world=runtime.world)
    common = dict(num_workers=config.workers, pin_memory=runtime.device.type == "cuda",
                  persistent_workers=False, generator=torch.Generator())
    train_loader = DataLoader(train_set, batch_size=per_rank, sampler=sampler, drop_last=True, **common)
    val = RGBDPersonDataset(config.data, config.val_split, transform=Transform(TransformConfig(False, **geometry)),
                            cache_size=cache_size)
    val_indices = list(range(runtime.rank, len(val), runtime.world))
    val_loader = DataLoader(torch.utils.data.Subset(val, val_indices), batch_size=per_rank, shuffle=False, **common)
    return train_loader, train_set, sampler, val_loader


@dataclass
class TrainState:
    """Everything that changes while training and is restored on --resume."""

    model: nn.Module  # DDP-wrapped when distributed
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    scaler: torch.amp.GradScaler
    epoch: int = 0
    step_in_epoch: int = 0
    global_step: int = 0
    best: float = math.inf
    results: dict | None = None

    def payload(self, config: TrainConfig) -> dict:
        return {"model": _unwrap(self.model).state_dict(), "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(), "config": config.to_dict(), "epoch": self.epoch,
                "step_in_epoch": self.step_in_epoch, "global_step": self.global_step, "best": self.best,
                "results": self.results or {}, "rng": rng_state()}


@dataclass
class TrainResult:
    model: nn.Module  # the trained model (unwrapped from DDP), on its device
    results: dict  # the last validation results
    global_step: int


def resume_config(run: Path, epochs: int | None = None) -> TrainConfig:
    """The saved configuration of the run in `run`, optionally with another number of epochs."""
    checkpoint = load_checkpoint(Path(run) / "last.pt")
    config = TrainConfig.from_dict(checkpoint["config"])
    return replace(config, out=str(run), recipe=replace(config.recipe, epochs=epochs or config.recipe.epochs))


def rebuild_run(weights: Path, out: Path | None = None) -> Path:
    """Write RUN/last.pt from the fp32 weights that scripts/publish_weights.py wrote from a run's
    last.pt, so that `train(config, resume=True)` continues the run at the step they were written on a
    machine without its folder: the weights, schedule and data order as they were, the optimiser's
    moments started again. RUN, returned, is `out` or the folder the run was trained in."""
    checkpoint = load_checkpoint(weights, keep_dtype=True)
    progress = progress_of(checkpoint)
    if progress is None:
        raise CheckpointError(f"{weights}: holds no training progress (weights written before it was kept, or "
                              f"not from a run's last.pt); start a new run from them with --init {weights}")
    if any(v.dtype != torch.float32 for v in checkpoint["model"].values() if v.is_floating_point()):
        raise CheckpointError(f"{weights}: reduced-precision weights cannot continue a run; use the run's fp32 "
                              f"weights (checkpoints/hdesnet_latest_fp32.safetensors)")
    config = TrainConfig.from_dict(checkpoint["config"])
    config = replace(config, out=str(out or config.out))
    _check_out(config, resume=False)
    torch.manual_seed(config.seed + progress["global_step"])
    model = build(config.model, **config.model_options)
    load_weights(model, checkpoint, config.model, config.model_options)
    optimizer = _optimizer(model, config)
    for group, base, lr in zip(optimizer.param_groups, progress["scheduler"]["base_lrs"],
                               progress["scheduler"]["_last_lr"]):
        group.update(initial_lr=base, lr=lr)
    Path(config.out).mkdir(parents=True, exist_ok=True)
    save_checkpoint(Path(config.out) / "last.pt", {"model": model.state_dict(), "optimizer": optimizer.state_dict(),
                                                   "config": config.to_dict(), "results": checkpoint["results"],
                                                   "rng": rng_state(), **progress})
    return Path(config.out)


def _check_out(config: TrainConfig, resume: bool) -> dict | None:
    """The checkpoint to resume from (None for a fresh run); refuses mismatches and clears the
    leftovers of a fresh run that died before its first checkpoint."""
    out = Path(config.out)
    if resume:
        checkpoint = load_checkpoint(out / "last.pt")
        saved = TrainConfig.from_dict(checkpoint["config"])
        if replace(saved, recipe=replace(saved.recipe, epochs=config.recipe.epochs)) != config:
            raise ValueError(f"{out / 'last.pt'}: was trained with another configuration; only the number of "
                             f"epochs can change on --resume")
        return checkpoint
    if (out / "last.pt").exists():
        raise ValueError(f"{out}: holds a run already; continue it with --resume {out} or choose another --out")
    leftovers = [out / name for name in RUN_FILES if (out / name).exists()]
    if leftovers:
        tqdm.write(f"{out}: removing the logs of a run that stopped before its first checkpoint")
        for path in leftovers:
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    return None


def restore(config: TrainConfig, runtime: Runtime, checkpoint: dict | None, steps_per_epoch: int) -> TrainState:
    """The model, optimiser and schedule of a fresh run (from --init weights if given) or of `checkpoint`."""
    torch.manual_seed(config.seed)
    model = build(config.model, **config.model_options)
    if config.init and checkpoint is None:
        load_weights(model, load_checkpoint(Path(config.init)), config.model, config.model_options, grow=True)
    if config.sync_bn:
        if runtime.device.type != "cuda":
            raise ValueError("--sync-bn needs CUDA (SyncBatchNorm has no CPU kernel)")
        model = nn.SyncBatchNorm.convert_sync_batchnorm(model)
    model = model.to(runtime.device, memory_format=_memory_format(config))
    optimizer = _optimizer(model, config)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: lr_factor(config, step, steps_per_epoch))
    higher = VAL_METRICS[config.val_metric]
    state = TrainState(model, optimizer, scheduler, torch.amp.GradScaler("cuda", enabled=config.precision == "fp16"),
                       best=-math.inf if higher else math.inf)
    if checkpoint is not None:
        model.load_state_dict(checkpoint["model"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        scheduler.load_state_dict(checkpoint["scheduler"])
        state.epoch, state.step_in_epoch = checkpoint["epoch"], checkpoint["step_in_epoch"]
        state.global_step, state.best = checkpoint["global_step"], checkpoint["best"]
        state.results = checkpoint.get("results", {})
        restore_rng(checkpoint["rng"])
    if runtime.distributed:
        state.model = DistributedDataParallel(model, device_ids=[runtime.device.index]
                                              if runtime.device.type == "cuda" else None)
    return state


def train_step(state: TrainState, batch: dict, config: TrainConfig, loss_config: LossConfig,
               runtime: Runtime) -> dict[str, float]:
    """One optimiser step on a batch; the losses, averaged across processes."""
    image = batch["image"].to(runtime.device, non_blocking=True).contiguous(memory_format=_memory_format(config))
    # the network predicts depth as the canonical camera would see it (scale 1 without one)
    scale = batch["depth_scale"].to(runtime.device, non_blocking=True).view(-1, 1, 1, 1)
    depth = batch["depth"].to(runtime.device, non_blocking=True) / scale
    labels = batch["labels"].to(runtime.device, non_blocking=True)
    instance = (batch["instance"].to(runtime.device, non_blocking=True)  # only the person distance loss reads it
                if loss_config.person_distance_weight else None)
    with _autocast(config, runtime.device):
        outputs = state.model(image)
    losses = total_loss({k: v.float() for k, v in outputs.items()}, depth, labels, loss_config, instance)
    if not torch.isfinite(losses["loss"]):
        raise FloatingPointError(f"loss became {losses['loss'].item()} at step {state.global_step}; "
                                 f"lower --lr or use --precision fp32")
    state.optimizer.zero_grad(set_to_none=True)
    state.scaler.scale(losses["loss"]).backward()
    state.scaler.step(state.optimizer)
    state.scaler.update()
    state.scheduler.step()
    state.global_step += 1
    state.step_in_epoch += 1
    return {k: mean_across(v, runtime).item() for k, v in losses.items()}


def validate_and_checkpoint(state: TrainState, config: TrainConfig, val_loader: DataLoader, runtime: Runtime,
                            logger: RunLogger, progress: bool) -> None:
    """Score the model on the validation split, log it, write RUN/last.pt, and RUN/best.pt when it improved."""
    module = _unwrap(state.model)
    state.results = evaluate(module, val_loader, runtime, num_classes=module.num_classes,
                             max_depth_m=config.max_depth_m, channels_last=config.channels_last, progress=progress)
    logger.log("val", state.epoch, state.global_step, state.results)
    score = state.results.get(config.val_metric)
    higher = VAL_METRICS[config.val_metric]
    improved = score is not None and (score > state.best if higher else score < state.best)
    if improved:
        state.best = score
    out = Path(config.out)
    improved = improved or not (out / "best.pt").exists()  # a run always has a best.pt
    if runtime.is_main:
        payload = state.payload(config)
        save_checkpoint(out / "last.pt", payload)
        if improved:
            save_checkpoint(out / "best.pt", payload)
        if config.keep_validated:
            save_weights(out / "steps" / f"step{state.global_step}.safetensors", payload, dtype=None)
    if runtime.is_main and progress:
        r = state.results
        tqdm.write(f"epoch {state.epoch}, step {state.global_step}: RMSE {_fmt(r.get('rmse'))} m, "
                   f"δ1 {_fmt(r.get('delta1'))}, People IoU {_fmt(r.get('people_iou'))}, person distance "
                   f"{_fmt(r.get('person_distance_rel'))}" + (" (best)" if improved else ""))


def train_one_epoch(state: TrainState, config: TrainConfig, loaders: tuple, runtime: Runtime, logger: RunLogger,
                    *, progress: bool, stop_after_steps: int | None) -> bool:
    """The rest of the current epoch; False when `stop_after_steps` ended it early (checkpointed)."""
    train_loader, train_set, sampler, val_loader = loaders
    loss_config = LossConfig(config.depth_weight, config.seg_weight, person_depth_weight=config.person_depth_weight,
                             depth_loss=config.depth_loss, silog_lambda=config.silog_lambda,
                             person_distance_weight=config.person_distance_weight,
                             seg_at_label_size=config.seg_at_label_size, person_iou_weight=config.person_iou_weight)
    train_set.set_epoch(state.epoch)
    sampler.set_epoch(state.epoch, state.step_in_epoch)
    state.model.train()
    bar = tqdm(total=sampler.batches_per_epoch(), initial=state.step_in_epoch, unit="batch",
               desc=f"epoch {state.epoch + 1}/{config.recipe.epochs}",
               disable=True if not (progress and runtime.is_main) else None)
    tick = time.perf_counter()
    try:
        for batch in train_loader:
            values = train_step(state, batch, config, loss_config, runtime)
            now = time.perf_counter()
            speed = config.recipe.batch_size / max(now - tick, 1e-9)
            tick = now
            lr = state.optimizer.param_groups[0]["lr"]
            bar.set_postfix(loss=f"{values['loss']:.4f}", lr=f"{lr:.2e}", img_s=f"{speed:.1f}")
            bar.update()
            logger.log("train", state.epoch, state.global_step, {
                "loss": values["loss"], "depth_loss": values["depth"], "seg_loss": values["seg"], "lr": lr,
                "images_per_s": speed})
            if stop_after_steps is not None and state.global_step >= stop_after_steps:
                if runtime.is_main:
                    save_checkpoint(Path(config.out) / "last.pt", state.payload(config))
                return False
            if config.val_every_steps and state.global_step % config.val_every_steps == 0 \
                    and state.step_in_epoch < sampler.batches_per_epoch():
                validate_and_checkpoint(state, config, val_loader, runtime, logger, progress)
                state.model.train()
            elif state.global_step % config.ckpt_every_steps == 0 and runtime.is_main:
                save_checkpoint(Path(config.out) / "last.pt", state.payload(config))
    finally:
        bar.close()
    state.epoch, state.step_in_epoch = state.epoch + 1, 0
    return True


def train(config: TrainConfig, *, resume: bool = False, progress: bool = True, stop_after_steps: int | None = None
          ) -> TrainResult:
    """Train (or, with `resume`, continue from RUN/last.pt) a run in `config.out`.

    stop_after_steps: end early after that global step (a checkpoint is written there).
    """
    checkpoint = _check_out(config, resume)
    runtime = setup(config.device)
    loaders = build_loaders(config, runtime)
    state = restore(config, runtime, checkpoint, loaders[2].batches_per_epoch())
    out = Path(config.out)
    if runtime.is_main:
        out.mkdir(parents=True, exist_ok=True)
        config.save(out / "config.json")
    logger = RunLogger(out, runtime.is_main, resume_step=state.global_step if checkpoint is not None else None)
    done = stop_after_steps is not None and state.global_step >= stop_after_steps
    try:
        while state.epoch < config.recipe.epochs and not done:
            if not train_one_epoch(state, config, loaders, runtime, logger, progress=progress,
                                   stop_after_steps=stop_after_steps):
                break
            validate_and_checkpoint(state, config, loaders[3], runtime, logger, progress)
    finally:
        logger.close()
    return TrainResult(_unwrap(state.model), state.results or {}, state.global_step)


def _memory_format(config: TrainConfig) -> torch.memory_format:
    return torch.channels_last if config.channels_last else torch.contiguous_format


def _unwrap(model: nn.Module) -> nn.Module:
    return model.module if isinstance(model, DistributedDataParallel) else model


def _fmt(value) -> str:
    return "—" if value is None else f"{value:.4f}"


__all__ = ["CheckpointError", "TrainResult", "train"]
