"""`hdes train`: the training loop. Resumable to the step, deterministic for a seed, DDP-ready."""

from __future__ import annotations

import math
import time
from contextlib import nullcontext
from dataclasses import dataclass, replace
from pathlib import Path

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader
from tqdm import tqdm

from ..data.dataset import RGBDPersonDataset
from ..data.transforms import Transform, TransformConfig
from ..losses import LossConfig, total_loss
from ..models import build
from .checkpoint import (CheckpointError, load_checkpoint, load_weights, restore_rng, rng_state,
                         save_checkpoint)
from .config import VAL_METRICS, TrainConfig
from .data import AugmentedDataset, EpochSampler
from .distributed import Runtime, mean_across, setup
from .evaluate import evaluate
from .logger import RunLogger


def _optimizer(model: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    r = config.recipe
    if r.optimizer == "sgd":
        return torch.optim.SGD(model.parameters(), lr=r.lr, momentum=r.momentum, weight_decay=r.weight_decay)
    return torch.optim.Adam(model.parameters(), lr=r.lr, betas=(r.momentum, 0.999), weight_decay=r.weight_decay)


def _autocast(config: TrainConfig, device: torch.device):
    if config.precision == "fp32":
        return nullcontext()
    if config.precision == "fp16" and device.type != "cuda":
        raise ValueError("--precision fp16 needs CUDA; use bf16 on the CPU")
    return torch.autocast(device.type, dtype=torch.bfloat16 if config.precision == "bf16" else torch.float16)


def _loaders(config: TrainConfig, runtime: Runtime) -> tuple[DataLoader, AugmentedDataset, EpochSampler, DataLoader]:
    if config.recipe.batch_size % runtime.world:
        raise ValueError(f"--batch-size {config.recipe.batch_size} must be a multiple of the {runtime.world} processes")
    per_rank = config.recipe.batch_size // runtime.world
    train = AugmentedDataset(
        RGBDPersonDataset(config.data, "train"),
        Transform(TransformConfig(config.hflip, config.resize, config.crop, config.color_jitter)), config.seed)
    if len(train) < config.recipe.batch_size:
        raise ValueError(f"{config.data}: {len(train)} training frames, fewer than --batch-size "
                         f"{config.recipe.batch_size}")
    sampler = EpochSampler(len(train), per_rank, seed=config.seed, rank=runtime.rank, world=runtime.world)
    common = dict(num_workers=config.workers, pin_memory=runtime.device.type == "cuda",
                  persistent_workers=False, generator=torch.Generator())
    train_loader = DataLoader(train, batch_size=per_rank, sampler=sampler, drop_last=True, **common)
    val = RGBDPersonDataset(config.data, config.val_split, transform=Transform(TransformConfig(False, config.resize)))
    val_indices = list(range(runtime.rank, len(val), runtime.world))
    val_loader = DataLoader(torch.utils.data.Subset(val, val_indices), batch_size=per_rank, shuffle=False, **common)
    return train_loader, train, sampler, val_loader


def _payload(model, optimizer, scheduler, config, epoch, step_in_epoch, global_step, best, results) -> dict:
    return {"model": _unwrap(model).state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
            "config": config.to_dict(), "epoch": epoch, "step_in_epoch": step_in_epoch, "global_step": global_step,
            "best": best, "results": results, "rng": rng_state()}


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


def train(config: TrainConfig, *, resume: bool = False, progress: bool = True, stop_after_steps: int | None = None
          ) -> TrainResult:
    """Train (or, with `resume`, continue from RUN/last.pt) a run in `config.out`.

    stop_after_steps: end early after that global step (a checkpoint is written there).
    """
    out = Path(config.out)
    checkpoint = None
    if resume:
        checkpoint = load_checkpoint(out / "last.pt")
        saved = TrainConfig.from_dict(checkpoint["config"])
        if replace(saved, recipe=replace(saved.recipe, epochs=config.recipe.epochs)) != config:
            raise ValueError(f"{out / 'last.pt'}: was trained with another configuration; only the number of "
                             f"epochs can change on --resume")
    elif (out / "last.pt").exists():
        raise ValueError(f"{out}: holds a run already; continue it with --resume {out} or choose another --out")
    runtime = setup(config.device)
    torch.manual_seed(config.seed)
    model = build(config.model, **config.model_options)
    if config.init and checkpoint is None:
        load_weights(model, load_checkpoint(Path(config.init)), config.model, config.model_options)
    if config.sync_bn:
        if runtime.device.type != "cuda":
            raise ValueError("--sync-bn needs CUDA (SyncBatchNorm has no CPU kernel)")
        model = nn.SyncBatchNorm.convert_sync_batchnorm(model)
    memory_format = torch.channels_last if config.channels_last else torch.contiguous_format
    model = model.to(runtime.device, memory_format=memory_format)
    optimizer = _optimizer(model, config)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, config.recipe.lr_step_epochs, config.recipe.lr_gamma)
    epoch, step_in_epoch, global_step = 0, 0, 0
    higher = VAL_METRICS[config.val_metric]
    best = -math.inf if higher else math.inf
    if checkpoint is not None:
        model.load_state_dict(checkpoint["model"])
        optimizer.load_state_dict(checkpoint["optimizer"])
        scheduler.load_state_dict(checkpoint["scheduler"])
        epoch, step_in_epoch = checkpoint["epoch"], checkpoint["step_in_epoch"]
        global_step, best = checkpoint["global_step"], checkpoint["best"]
        restore_rng(checkpoint["rng"])
    if runtime.distributed:
        model = DistributedDataParallel(model, device_ids=[runtime.device.index] if runtime.device.type == "cuda"
                                        else None)
    train_loader, train_set, sampler, val_loader = _loaders(config, runtime)
    scaler = torch.amp.GradScaler("cuda", enabled=config.precision == "fp16")
    loss_config = LossConfig(config.depth_weight, config.seg_weight, person_depth_weight=config.person_depth_weight)
    if runtime.is_main:
        out.mkdir(parents=True, exist_ok=True)
        config.save(out / "config.json")
    logger = RunLogger(out, runtime.is_main, resume_step=global_step if checkpoint is not None else None)
    results: dict = checkpoint.get("results", {}) if checkpoint else {}

    def save(name: str) -> None:
        if runtime.is_main:
            save_checkpoint(out / name, _payload(model, optimizer, scheduler, config, epoch, step_in_epoch,
                                                 global_step, best, results))

    try:
        while epoch < config.recipe.epochs:
            train_set.set_epoch(epoch)
            sampler.set_epoch(epoch, step_in_epoch)
            model.train()
            bar = tqdm(total=sampler.batches_per_epoch(), initial=step_in_epoch, unit="batch",
                       desc=f"epoch {epoch + 1}/{config.recipe.epochs}",
                       disable=True if not (progress and runtime.is_main) else None)
            tick = time.perf_counter()
            for batch in train_loader:
                image = batch["image"].to(runtime.device, non_blocking=True).contiguous(memory_format=memory_format)
                depth = batch["depth"].to(runtime.device, non_blocking=True)
                labels = batch["labels"].to(runtime.device, non_blocking=True)
                with _autocast(config, runtime.device):
                    outputs = model(image)
                losses = total_loss({k: v.float() for k, v in outputs.items()}, depth, labels, loss_config)
                if not torch.isfinite(losses["loss"]):
                    raise FloatingPointError(f"loss became {losses['loss'].item()} at step {global_step}; "
                                             f"lower --lr or use --precision fp32")
                optimizer.zero_grad(set_to_none=True)
                scaler.scale(losses["loss"]).backward()
                scaler.step(optimizer)
                scaler.update()
                global_step += 1
                step_in_epoch += 1
                now = time.perf_counter()
                speed = config.recipe.batch_size / max(now - tick, 1e-9)
                tick = now
                values = {k: mean_across(v, runtime).item() for k, v in losses.items()}
                lr = optimizer.param_groups[0]["lr"]
                bar.set_postfix(loss=f"{values['loss']:.4f}", lr=f"{lr:.2e}", img_s=f"{speed:.1f}")
                bar.update()
                logger.log("train", epoch, global_step, {"loss": values["loss"], "depth_loss": values["depth"],
                                                         "seg_loss": values["seg"], "lr": lr, "images_per_s": speed})
                if global_step % config.ckpt_every_steps == 0:
                    save("last.pt")
                if stop_after_steps is not None and global_step >= stop_after_steps:
                    save("last.pt")
                    return TrainResult(_unwrap(model), results, global_step)
            bar.close()
            scheduler.step()
            epoch, step_in_epoch = epoch + 1, 0
            module = _unwrap(model)
            results = evaluate(module, val_loader, runtime, num_classes=module.num_classes,
                               max_depth_m=config.max_depth_m, channels_last=config.channels_last, progress=progress)
            logger.log("val", epoch, global_step, results)
            score = results.get(config.val_metric)
            improved = score is not None and (score > best if higher else score < best)
            if improved:
                best = score
            improved = improved or not (out / "best.pt").exists()  # a run always has a best.pt
            save("last.pt")
            if improved:
                save("best.pt")
            if runtime.is_main and progress:
                tqdm.write(f"epoch {epoch}: RMSE {_fmt(results.get('rmse'))} m, δ1 {_fmt(results.get('delta1'))}, "
                           f"People IoU {_fmt(results.get('people_iou'))}" + (" (best)" if improved else ""))
    finally:
        logger.close()
    return TrainResult(_unwrap(model), results, global_step)


def _unwrap(model: nn.Module) -> nn.Module:
    return model.module if isinstance(model, DistributedDataParallel) else model


def _fmt(value) -> str:
    return "—" if value is None else f"{value:.4f}"


__all__ = ["CheckpointError", "TrainResult", "train"]
