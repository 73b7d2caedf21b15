"""Posed, clothed people from the `anny` body model (MakeHuman-based, CC0 data in its wheel).

Model frame: metres, z up, the person faces -y, their left is +x. `BodyModel.posed()` returns
vertices with the feet on z = 0 and per-vertex colours for skin, hair, eyes and clothes.
"""

from __future__ import annotations

import fcntl
import functools
import importlib.util
import math
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import beta as beta_distribution

from .presets import BODY_HEIGHTS

ACTIVITIES = ("stand", "walk", "sit", "bend", "arms_up", "wave", "crouch", "lie")
ADULT_AGE_WHO = (0.77, 0.88)  # anny's ages of 18 and about 77 years (its morphological-age anchors)

#: bone-name prefix -> body region (first match wins); everything else belongs to the head.
_REGION_PREFIXES = (
    ("foot", "feet"), ("toe", "feet"),
    ("wrist", "hands"), ("finger", "hands"), ("metacarpal", "hands"),
    ("lowerarm", "forearms"), ("upperarm", "torso"), ("shoulder", "torso"), ("clavicle", "torso"),
    ("spine", "torso"), ("breast", "torso"),
    ("lowerleg", "shins"), ("upperleg", "thighs"), ("pelvis", "thighs"), ("root", "thighs"),
    ("neck", "neck"), ("eye", "eyes"),
)
SKIN_TONES = np.array([(240, 205, 180), (228, 185, 150), (205, 150, 110), (170, 115, 80),
                       (125, 80, 55), (85, 55, 38)], dtype=np.float32) / 255
HAIR_COLOURS = np.array([(25, 20, 18), (60, 40, 25), (110, 75, 40), (170, 130, 80), (200, 180, 140),
                         (120, 120, 120), (130, 50, 30)], dtype=np.float32) / 255
CLOTH_COLOURS = np.array([(30, 35, 60), (200, 200, 205), (25, 25, 28), (150, 30, 35), (40, 90, 50),
                          (90, 120, 170), (210, 180, 120), (120, 70, 110), (230, 140, 40), (70, 70, 75),
                          (160, 150, 140), (20, 60, 110), (240, 240, 235), (100, 60, 40)],
                         dtype=np.float32) / 255


def default_cache_dir() -> Path:
    """HDES_CACHE, or ~/.cache/hdes."""
    return Path(os.environ.get("HDES_CACHE", Path.home() / ".cache" / "hdes"))


@dataclass(frozen=True)
class PersonLook:
    """Everything about a person that stays fixed over a sequence."""

    phenotype: dict[str, float]  # anny's gender, age, muscle, weight, height, proportions in [0, 1]
    skin: tuple[float, float, float]
    hair: tuple[float, float, float]
    long_hair: bool
    shirt: tuple[float, float, float]
    shirt_stripes: tuple[float, float, float] | None
    long_sleeves: bool
    trousers: tuple[float, float, float]
    shorts: bool
    shoes: tuple[float, float, float]
    checks: bool = False  # a checked shirt (with shirt_stripes as the second colour)
    trouser_stripes: tuple[float, float, float] | None = None

    @staticmethod
    def sample(rng: np.random.Generator, body_heights: str = "uniform") -> PersonLook:
        """A random look; body_heights (BODY_HEIGHTS) says how age and height are drawn. Both ways
        draw the same random numbers, so a scene differs between them in its people's bodies only."""
        child = rng.random() < 0.15
        phenotype = {
            "gender": float(rng.random()),
            "age": float(rng.uniform(0.12, 0.4) if child else rng.uniform(0.45, 0.95)),
            "muscle": float(rng.uniform(0.2, 0.8)), "weight": float(rng.uniform(0.2, 0.85)),
            "height": float(rng.uniform(0.15, 0.85)), "proportions": float(rng.uniform(0.3, 0.7)),
        }
        if body_heights == "who":
            phenotype = who_calibrated(phenotype, child)
        elif body_heights != "uniform":
            raise ValueError(f"unknown body heights {body_heights!r}; choose one of: {', '.join(BODY_HEIGHTS)}")
        pick = lambda palette: tuple(float(c) for c in np.clip(  # noqa: E731
            palette[rng.integers(len(palette))] * rng.uniform(0.85, 1.15), 0, 1))
        return PersonLook(
            phenotype=phenotype, skin=pick(SKIN_TONES), hair=pick(HAIR_COLOURS),
            # anny's gender 0 is male (its shape calibration: gender <= 0.5 draws boys' heights), so long
            # hair goes mostly to male bodies here: a slip kept, since every rendered set depends on it
            long_hair=bool(rng.random() < (0.6 if phenotype["gender"] < 0.5 else 0.1)),
            shirt=pick(CLOTH_COLOURS), shirt_stripes=pick(CLOTH_COLOURS) if rng.random() < 0.3 else None,
            long_sleeves=bool(rng.random() < 0.6), trousers=pick(CLOTH_COLOURS), shorts=bool(rng.random() < 0.15),
            shoes=pick(CLOTH_COLOURS[[0, 2, 9, 12, 13]]),
        )


def who_calibrated(phenotype: dict[str, float], child: bool) -> dict[str, float]:
    """A "uniform" phenotype redrawn as anny's shape calibration says people are: adults aged 18-77
    (anny age ADULT_AGE_WHO; "uniform" adults span 0.45-0.95, from 12-year-olds on) and the height
    dial at the same quantile of anny's height distribution for that age and sex (Beta distributions
    fitted to WHO growth data, shipped in anny's wheel). Adults then stand 1.74 +- 0.08 m (men) and
    1.63 +- 0.09 m (women), against 1.79 +- 0.23 m for "uniform" (docs/DATASETS.md)."""
    age = phenotype["age"]
    if not child:
        low, high = ADULT_AGE_WHO
        age = low + (age - 0.45) / 0.5 * (high - low)
    quantile = float(np.clip((phenotype["height"] - 0.15) / 0.7, 0.005, 0.995))
    alpha, beta = (float(np.interp(age, anchors, values)) for anchors, values in
                   _who_height_anchors("boys" if phenotype["gender"] <= 0.5 else "girls"))
    return {**phenotype, "age": age, "height": float(beta_distribution.ppf(quantile, alpha, beta))}


@functools.lru_cache(maxsize=2)
def _who_height_anchors(group: str) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """((ages, alphas), (ages, betas)) of anny's height distribution for "boys" or "girls"."""
    import torch

    # found without importing anny, which reads ANNY_CACHE_DIR once, at import (BodyModel sets it)
    path = Path(importlib.util.find_spec("anny").origin).parent / "data" / "shape_calibration" / f"{group}.pth"
    table = torch.load(path, weights_only=True, map_location="cpu")["conditional_height_distribution"]
    ages = table["age_anchors"].numpy()
    return (ages, table["alpha_anchors"].numpy()), (ages, table["beta_anchors"].numpy())


def pose_rotations(activity: str, phase: float) -> dict[str, tuple[float, float, float]]:
    """Bone -> rotation vector (radians, world-aligned axes at rest, anny's 'local-ref').

    phase in [0, 1) animates the activity (gait cycle, wave, sway).
    """
    if activity not in ACTIVITIES:
        raise ValueError(f"unknown activity {activity!r}; choose one of: {', '.join(ACTIVITIES)}")
    s = math.sin(2 * math.pi * phase)
    c = math.cos(2 * math.pi * phase)
    arms_down = {"upperarm01.L": (0.0, 0.65, 0.0), "upperarm01.R": (0.0, -0.65, 0.0)}
    rotations: dict[str, tuple[float, float, float]] = dict(arms_down)
    if activity == "stand":
        rotations["spine03"] = (0.02 * s, 0.0, 0.03 * c)
    elif activity == "walk":
        swing = 0.45
        rotations.update({
            "upperleg01.L": (-swing * s, 0.0, 0.0), "upperleg01.R": (swing * s, 0.0, 0.0),
            "lowerleg01.L": (0.15 + 0.55 * max(0.0, c), 0.0, 0.0),
            "lowerleg01.R": (0.15 + 0.55 * max(0.0, -c), 0.0, 0.0),
            "upperarm01.L": (0.35 * s, 0.65, 0.0), "upperarm01.R": (-0.35 * s, -0.65, 0.0),
            "lowerarm01.L": (-0.3, 0.0, 0.0), "lowerarm01.R": (-0.3, 0.0, 0.0),
        })
    elif activity == "sit":
        rotations.update({
            "upperleg01.L": (-1.5, 0.0, -0.08), "upperleg01.R": (-1.5, 0.0, 0.08),
            "lowerleg01.L": (1.45, 0.0, 0.0), "lowerleg01.R": (1.45, 0.0, 0.0),
            "lowerarm01.L": (-0.9 - 0.1 * s, 0.0, 0.0), "lowerarm01.R": (-0.9, 0.0, 0.0),
            "spine02": (0.08, 0.0, 0.0),
        })
    elif activity == "bend":
        lean = 0.28 + 0.05 * s  # +x tilts an upward bone forward (-y)
        rotations.update({f"spine0{k}": (lean, 0.0, 0.0) for k in (2, 3, 4, 5)})
        rotations.update({"upperleg01.L": (-0.25, 0.0, 0.0), "upperleg01.R": (-0.25, 0.0, 0.0),
                          "upperarm01.L": (-0.4, 0.5, 0.0), "upperarm01.R": (-0.4, -0.5, 0.0)})
    elif activity == "arms_up":
        rotations.update({"upperarm01.L": (0.0, -2.3 - 0.1 * s, 0.0), "upperarm01.R": (0.0, 2.3 + 0.1 * s, 0.0),
                          "lowerarm01.L": (0.0, -0.2, 0.0), "lowerarm01.R": (0.0, 0.2, 0.0)})
    elif activity == "wave":
        rotations.update({"upperarm01.R": (0.0, 1.9, 0.0), "lowerarm01.R": (0.0, 0.5 + 0.45 * s, 0.0)})
    elif activity == "crouch":
        rotations.update({
            "upperleg01.L": (-1.9, 0.0, -0.15), "upperleg01.R": (-1.9, 0.0, 0.15),
            "lowerleg01.L": (2.2, 0.0, 0.0), "lowerleg01.R": (2.2, 0.0, 0.0),
            "spine02": (0.35 + 0.03 * s, 0.0, 0.0), "spine03": (0.2, 0.0, 0.0),
            "upperarm01.L": (-0.6, 0.5, 0.0), "upperarm01.R": (-0.6, -0.5, 0.0),
            "lowerarm01.L": (-0.8, 0.0, 0.0), "lowerarm01.R": (-0.8, 0.0, 0.0),
        })
    elif activity == "lie":  # a relaxed rest pose; the generator lays the body down on its back
        rotations.update({"upperleg01.L": (-0.1 * s, 0.0, -0.1), "upperleg01.R": (0.0, 0.0, 0.1),
                          "lowerleg01.L": (0.2, 0.0, 0.0), "upperarm01.L": (0.0, 1.1, 0.0),
                          "upperarm01.R": (0.0, -1.1, 0.0)})
    return rotations


@contextmanager
def _native_stderr_silenced():
    """Send file descriptor 2 to /dev/null for the block (messages printed by C libraries, not Python's)."""
    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class BodyModel:
    """Wraps anny: one instance per process (loading takes ~1 s once its cache exists)."""

    def __init__(self, cache_dir: Path | None = None):
        cache = Path(os.environ.setdefault("ANNY_CACHE_DIR", str(Path(cache_dir or default_cache_dir()) / "anny")))
        cache.parent.mkdir(parents=True, exist_ok=True)
        # one process builds the cache while parallel workers wait for it, instead of racing
        with open(cache.parent / "anny.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not cache.exists():
                print(f"hdes: building the body-model cache in {cache} (~800 MB, about 90 s, once)",
                      file=sys.stderr, flush=True)
            import warp  # anny's skinning kernels; quiet, so the CLI's output stays readable

            warp.config.log_level = warp.LOG_ERROR
            with _native_stderr_silenced():  # warp's CUDA probe prints a warning from C on machines without a GPU
                warp.init()
            import anny  # imported here: heavy, and it reads ANNY_CACHE_DIR at import
            import roma
            import torch

            self._torch, self._roma = torch, roma
            self.model = anny.Anny().to(dtype=torch.float32)
        self.bones = list(self.model.bone_labels)
        self.faces = self.model.faces.numpy().astype(np.int32)
        weights = self.model.vertex_bone_weights.numpy()
        indices = self.model.vertex_bone_indices.numpy()
        dominant = indices[np.arange(len(indices)), weights.argmax(1)]
        self.vertex_region = np.array([self._region(self.bones[b]) for b in dominant])

    @staticmethod
    def _region(bone: str) -> str:
        for prefix, region in _REGION_PREFIXES:
            if bone.startswith(prefix):
                return region
        return "head"

    def _run(self, look: PersonLook, rotations: dict[str, tuple[float, float, float]]):
        torch = self._torch
        poses = torch.eye(4)[None, None].repeat(1, len(self.bones), 1, 1)
        for bone, rotvec in rotations.items():
            poses[0, self.bones.index(bone), :3, :3] = self._roma.rotvec_to_rotmat(torch.tensor(rotvec))
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # the same arithmetic in every process: bit-identical across worker counts
        try:
            with torch.no_grad():
                out = self.model(pose_parameters=poses, phenotype_kwargs=dict(look.phenotype))
        finally:
            torch.set_num_threads(threads)
        return out["rest_vertices"][0].numpy(), out["vertices"][0].numpy()

    def colours(self, look: PersonLook) -> np.ndarray:
        """(V, 3) float32 RGB in [0, 1] for this look (computed on the rest pose)."""
        rest, _ = self._run(look, {})
        region = self.vertex_region
        colours = np.empty((len(rest), 3), np.float32)
        colours[:] = look.skin
        height = rest[:, 2].max() - rest[:, 2].min()
        head = region == "head"
        head_top = rest[head, 2].max()
        back = rest[head, 1].mean()
        hair = head & ((rest[:, 2] > head_top - 0.055 * height)
                       | ((rest[:, 1] > back + 0.01 * height) & (rest[:, 2] > head_top - 0.085 * height)))
        if look.long_hair:
            hair |= (np.isin(region, ["head", "neck"]) & (rest[:, 1] > back + 0.015 * height)
                     & (rest[:, 2] > head_top - 0.16 * height))
        shirt = np.isin(region, ["torso"] + (["forearms"] if look.long_sleeves else []))
        trousers = np.isin(region, ["thighs"] + ([] if look.shorts else ["shins"]))
        colours[shirt] = look.shirt
        if look.shirt_stripes is not None:
            stripes = np.sin(rest[:, 2] * 2 * np.pi / (0.05 * height)) > 0.3
            if look.checks:
                stripes ^= np.sin(rest[:, 0] * 2 * np.pi / (0.05 * height)) > 0.3
            colours[shirt & stripes] = look.shirt_stripes
        colours[trousers] = look.trousers
        if look.trouser_stripes is not None:
            side_seam = np.abs(np.abs(rest[:, 0]) - 0.06 * height) < 0.012 * height
            colours[trousers & side_seam] = look.trouser_stripes
        colours[region == "feet"] = look.shoes
        colours[hair] = look.hair
        colours[region == "eyes"] = (0.12, 0.09, 0.07)
        # a little per-vertex variation so surfaces are not flat
        shade = 1.0 + 0.06 * np.sin(rest[:, 0] * 91.0 + rest[:, 1] * 57.0 + rest[:, 2] * 73.0)
        return np.clip(colours * shade[:, None], 0, 1).astype(np.float32)

    def posed(self, look: PersonLook, activity: str, phase: float) -> np.ndarray:
        """Posed vertices (V, 3) metres, feet on z = 0."""
        _, vertices = self._run(look, pose_rotations(activity, phase))
        return (vertices - np.array([0.0, 0.0, vertices[:, 2].min()], np.float32)).astype(np.float32)

    def seat(self, vertices: np.ndarray) -> tuple[float, float, float]:
        """Under a sitting pose: seat height (m), and the seat's front and back edges (y, model frame).

        The seat runs from just behind the calves to the back of the buttocks.
        """
        thighs = vertices[self.vertex_region == "thighs"]
        shins = vertices[self.vertex_region == "shins"]
        return float(np.percentile(thighs[:, 2], 2)), float(shins[:, 1].max() + 0.03), float(thighs[:, 1].max())
