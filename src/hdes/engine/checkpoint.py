"""Checkpoints: plain dicts of state dicts, config and RNG states, written atomically.

Never a pickled module: `torch.load(..., weights_only=True)` reads them back.
"""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..data.format import atomic_path, remove_stale_temp_files
from ..models import build
from ..models.registry import options as registry_options

CHECKPOINT_FORMAT = "hdes-checkpoint/1"
#: what weights files keep of a run's last.pt besides the weights, so that the run can continue
#: on a machine that lacks its folder (`hdes.engine.trainer.rebuild_run`)
PROGRESS_KEYS = ("epoch", "step_in_epoch", "global_step", "best", "scheduler")


class CheckpointError(ValueError):
    """A checkpoint is unreadable or does not fit; the message names the file."""


def save_checkpoint(path: Path, payload: dict) -> None:
    """torch.save to a temp file, then rename: `path` is always a complete checkpoint. Temp files
    of earlier writes that were killed (kill -9) are removed once a new one is in place."""
    with atomic_path(path) as tmp:
        torch.save({"format": CHECKPOINT_FORMAT, **payload}, tmp)
    remove_stale_temp_files(path)


def save_weights(path: Path, checkpoint: dict, dtype: torch.dtype | None = torch.float16) -> None:
    """Weights only, as safetensors (fp16 by default; dtype None keeps each tensor's), with the run's
    config and results as metadata, and its progress and fusion calibration where the checkpoint has them."""
    import json

    from safetensors.torch import save_file

    tensors = {k: (v.to(dtype) if dtype is not None and v.is_floating_point() else v).contiguous()
               for k, v in checkpoint["model"].items()}
    metadata = {"format": CHECKPOINT_FORMAT, "config": json.dumps(checkpoint["config"]),
                "results": json.dumps(checkpoint.get("results", {}))}
    if checkpoint.get("fusion") is not None:
        metadata["fusion"] = json.dumps(checkpoint["fusion"])
    progress = progress_of(checkpoint)
    if progress is not None:
        metadata["progress"] = json.dumps(progress)
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)


def progress_of(checkpoint: dict) -> dict | None:
    """A run's progress (PROGRESS_KEYS) from its last.pt, or as a weights file keeps it; None if neither holds it."""
    if all(key in checkpoint for key in PROGRESS_KEYS):
        return {key: checkpoint[key] for key in PROGRESS_KEYS}
    return checkpoint.get("progress")


def write_fusion_calibration(path: Path, fusion: dict) -> None:
    """Store a fusion calibration (`hdes.perception.geometry.FusionCalibration.to_dict()`) in a
    .safetensors weights file, its tensors unchanged (their dtype included)."""
    path = Path(path)
    if path.suffix != ".safetensors":
        raise CheckpointError(f"{path}: a fusion calibration is stored in .safetensors weights; "
                              f"write them with scripts/publish_weights.py or hdes.engine.checkpoint.save_weights")
    checkpoint = _load_safetensors(path, keep_dtype=True)
    save_weights(path, {**checkpoint, "fusion": fusion}, dtype=None)


def _load_safetensors(path: Path, keep_dtype: bool = False) -> dict:
    import json

    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            state = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as error:
        raise CheckpointError(f"{path}: not a readable safetensors file ({type(error).__name__})") from None
    if metadata.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not hdes weights (no {CHECKPOINT_FORMAT!r} metadata)")
    if not keep_dtype:
        state = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}
    return {"format": CHECKPOINT_FORMAT, "model": state, "config": json.loads(metadata["config"]),
            "results": json.loads(metadata.get("results", "{}")),
            "fusion": json.loads(metadata["fusion"]) if "fusion" in metadata else None,
            "progress": json.loads(metadata["progress"]) if "progress" in metadata else None}


def load_checkpoint(path: Path, keep_dtype: bool = False) -> dict:
    """An hdes checkpoint (.pt), weights file (.safetensors; in fp32 unless `keep_dtype`) or run folder (its best.pt)."""
    path = Path(path)
    if path.is_dir():
        path = path / "best.pt"
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint")
    if path.suffix == ".safetensors":
        return {**_load_safetensors(path, keep_dtype), "path": str(path)}
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many types for a damaged file
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(error).__name__}); "
                              f"use another one, e.g. RUN/last.pt") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path}: not an hdes checkpoint (no {CHECKPOINT_FORMAT!r} format tag)")
    payload["path"] = str(path)
    return payload


def model_spec(checkpoint: dict) -> tuple[str, dict]:
    config = checkpoint["config"]
    return config["model"], dict(config.get("model_options", {}))


def load_weights(model: nn.Module, checkpoint: dict, name: str, options: dict, *, grow: bool = False) -> None:
    """Load the checkpoint's model weights into `model` (built as name(**options)), or explain the mismatch.

    grow: the checkpoint may lack the model's `grown_modules` (layers an option adds), which then
    keep their initial weights, and a model with a `widened_state` may grow the checkpoint's
    tensors (HDES-Net: a wider decoder); every other tensor must still fit."""
    saved_name, saved_options = model_spec(checkpoint)
    path = checkpoint.get("path", "checkpoint")
    if saved_name != name:
        raise CheckpointError(f"{path}: holds a {saved_name!r} model, not {name!r}; pass --model {saved_name}")
    state = checkpoint["model"]
    grown = tuple(f"{module}." for module in getattr(model, "grown_modules", ()))
    if grow and grown:
        state = {**{k: v for k, v in model.state_dict().items() if k.startswith(grown) and k not in state}, **state}
    if grow and hasattr(model, "widened_state"):
        try:
            state = model.widened_state(state, {**registry_options(name), **saved_options})
        except ValueError as error:
            raise CheckpointError(f"{path}: {error}") from None
    try:
        model.load_state_dict(state)
    except RuntimeError:
        differing = {k: (saved_options.get(k), options.get(k)) for k in set(saved_options) | set(options)
                     if saved_options.get(k) != options.get(k)}
        detail = ", ".join(f"{k}={a!r} there vs {b!r} here" for k, (a, b) in sorted(differing.items()))
        built = f"{name}({', '.join(f'{k}={v!r}' for k, v in options.items())})"
        raise CheckpointError(f"{path}: weights do not fit {built}: {detail or _state_mismatch(model, state)}; "
                              f"pass the options it was trained with") from None


def _state_mismatch(model: nn.Module, state: dict) -> str:
    """A short account of how a state dict differs from a model's: counts and one example each."""
    expected = model.state_dict()
    kinds = {"missing": [k for k in expected if k not in state],
             "unexpected": [k for k in state if k not in expected],
             "of another shape": [k for k in expected if k in state and expected[k].shape != state[k].shape]}
    return ", ".join(f"{len(keys)} tensors {kind} (e.g. {keys[0]})" for kind, keys in kinds.items() if keys)


def model_from_checkpoint(path: Path) -> tuple[nn.Module, dict]:
    """Rebuild the model a checkpoint was trained as and load its weights."""
    checkpoint = load_checkpoint(path)
    name, options = model_spec(checkpoint)
    model = build(name, **options)
    load_weights(model, checkpoint, name, options)
    return model, checkpoint


def rng_state() -> dict:
    state = {"torch": torch.get_rng_state(), "numpy": _numpy_state(), "python": _python_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(("MT19937", np.array(state["numpy"]["keys"], dtype=np.uint32), state["numpy"]["pos"],
                         state["numpy"]["has_gauss"], state["numpy"]["cached_gaussian"]))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _numpy_state() -> dict:
    _, keys, pos, has_gauss, cached = np.random.get_state()
    return {"keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}


def _python_state() -> list:
    version, internal, gauss = random.getstate()
    return [version, list(internal), gauss]
