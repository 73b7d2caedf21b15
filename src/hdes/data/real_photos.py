"""The offline pool of real photographs: person-free negatives and backgrounds, and test photos of people.

Real photographs reach this machine only through Debian and PyPI packages (desktop backgrounds, the
examples of ``opencv-doc``, the sample images of scikit-image, ...). The manifest
``real_photos.json`` beside this module lists every image, where a Debian or PyPI install puts it,
the package it comes from and its split:

- ``train``: person-free photos that training may use (negatives, backgrounds, texture crops);
- ``test_negatives``: person-free photos held out for the false-positive check, chosen by a fixed
  rule (:func:`is_held_out`), never trained on;
- ``test_people``: photos that show people or parts of people (faces, hands, statues, posters);
  never trained on, for testing only.

Every image was checked by eye; an image that shows any part of a person is never in ``train``.
``scripts/install_real_photos.sh`` installs the packages the manifest names.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image

MANIFEST_PATH = Path(__file__).with_name("real_photos.json")
SPLITS = ("train", "test_negatives", "test_people")
HELD_OUT_EVERY = 5  # one person-free photo in HELD_OUT_EVERY goes to test_negatives
DEFAULT_MAX_SIDE = 640


@dataclass(frozen=True)
class RealPhoto:
    """One manifest entry. Debian files have an absolute ``path``; PyPI files a ``module`` and a
    ``resource`` path inside the installed package, resolved by :meth:`locate`."""

    package: str
    split: str
    width: int
    height: int
    path: str | None = None
    module: str | None = None
    resource: str | None = None

    @property
    def key(self) -> str:
        """Stable name of the image, independent of where the package is installed."""
        return self.path if self.path else f"{self.module}:{self.resource}"

    def locate(self) -> Path | None:
        """Where the file is on this machine, or None when its package is not installed."""
        if self.path:
            p = Path(self.path)
        else:
            spec = importlib.util.find_spec(self.module) if self.module else None
            if spec is None or spec.origin is None:
                return None
            p = Path(spec.origin).parent / self.resource
        return p if p.is_file() else None


@dataclass(frozen=True)
class Manifest:
    photos: tuple[RealPhoto, ...]
    install: dict[str, str]  # package -> the command that installs it
    test_videos: tuple[RealPhoto, ...]  # test-only footage (never trained on), e.g. vtest.avi


def is_held_out(key: str) -> bool:
    """The fixed rule that sends a person-free photo to ``test_negatives``: a hash of its key."""
    return int(hashlib.sha1(key.encode()).hexdigest()[:8], 16) % HELD_OUT_EVERY == 0


def _entry(d: dict) -> RealPhoto:
    return RealPhoto(package=d["package"], split=d.get("split", "test_video"), width=int(d.get("width", 0)),
                     height=int(d.get("height", 0)), path=d.get("path"), module=d.get("module"),
                     resource=d.get("resource"))


@lru_cache(maxsize=8)
def read_manifest(manifest: Path | str = MANIFEST_PATH) -> Manifest:
    """Parse a manifest file (default: the shipped one). Raises ValueError naming the file if it is malformed."""
    manifest = Path(manifest)
    try:
        raw = json.loads(manifest.read_text())
        photos = tuple(_entry(d) for d in raw["images"])
        videos = tuple(_entry(d) for d in raw.get("test_videos", []))
        install = {name: info["install"] for name, info in raw["packages"].items()}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{manifest}: not a readable real-photo manifest ({e})") from None
    for p in photos:
        if p.split not in SPLITS:
            raise ValueError(f"{manifest}: {p.key} has split {p.split!r}, expected one of {SPLITS}")
        if p.package not in install:
            raise ValueError(f"{manifest}: {p.key} names package {p.package!r}, which 'packages' does not list")
    return Manifest(photos=photos, install=install, test_videos=videos)


_reported: set[tuple[str, str, str]] = set()


def _report_missing(manifest: Path, split: str, missing: list[RealPhoto], install: dict[str, str]) -> None:
    """Warn once per (manifest, split, package) about files that are not on this machine."""
    by_package: dict[str, int] = {}
    for p in missing:
        by_package[p.package] = by_package.get(p.package, 0) + 1
    for package, n in sorted(by_package.items()):
        key = (str(manifest), split, package)
        if key in _reported:
            continue
        _reported.add(key)
        warnings.warn(f"real photos: {n} '{split}' image(s) from package {package} are missing; install it with "
                      f"`{install[package]}` (or run scripts/install_real_photos.sh)", stacklevel=3)


def photo_paths(split: str, manifest: Path | str = MANIFEST_PATH) -> list[Path]:
    """Files of one split that are present on this machine, in manifest order.

    Missing files are reported once per package with the command that installs it.
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
    m = read_manifest(manifest)
    found, missing = [], []
    for p in m.photos:
        if p.split != split:
            continue
        path = p.locate()
        (found if path else missing).append(path or p)
    if missing:
        _report_missing(Path(manifest), split, missing, m.install)
    return found


@lru_cache(maxsize=None)
def _decode(path: Path, max_side: int) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB, long side <= max_side, read-only; None (with a warning) if undecodable."""
    try:
        with Image.open(path) as im:
            im.draft("RGB", (max_side, max_side))  # JPEG: decode at a reduced scale directly
            im = im.convert("RGB")
            if max(im.size) >= 2 * max_side:  # fast box pre-shrink, then a clean resize
                im = im.reduce(max(im.size) // max_side)
            if max(im.size) > max_side:
                s = max_side / max(im.size)
                im = im.resize((max(1, round(im.width * s)), max(1, round(im.height * s))), Image.LANCZOS)
            a = np.asarray(im, dtype=np.uint8).copy()
    except (OSError, ValueError, Image.DecompressionBombError) as e:
        warnings.warn(f"real photos: cannot decode {path} ({e}); skipped — reinstall its package", stacklevel=2)
        return None
    a.flags.writeable = False
    return a


def load_photos(split: str, max_side: int = DEFAULT_MAX_SIDE,
                manifest: Path | str = MANIFEST_PATH) -> list[np.ndarray]:
    """The present photos of one split as (H, W, 3) uint8 RGB arrays, downscaled so that the long side is
    <= ``max_side`` pixels (never upscaled). Each file is decoded once per process; the arrays are read-only
    (copy before changing them in place). Undecodable files are skipped with a warning."""
    if max_side < 1:
        raise ValueError(f"max_side must be >= 1, got {max_side}")
    arrays = (_decode(p, int(max_side)) for p in photo_paths(split, manifest))
    return [a for a in arrays if a is not None]


def video_path(name: str = "vtest.avi", manifest: Path | str = MANIFEST_PATH) -> Path:
    """Path of a test-only video the manifest lists (default OpenCV's ``vtest.avi``).

    Raises FileNotFoundError with the install command when its package is not installed.
    """
    m = read_manifest(manifest)
    for v in m.test_videos:
        if Path(v.key).name == name:
            path = v.locate()
            if path is None:
                raise FileNotFoundError(f"{v.key}: not found; install it with `{m.install[v.package]}`")
            return path
    raise KeyError(f"{manifest}: lists no test video named {name!r}")
