"""Frame sources for `hdes run`: an image, a folder of images, a video file or a camera index."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True)
class Frame:
    index: int
    name: str  # file name ("x.png"), or "frame_000123" for videos and cameras
    timestamp_s: float  # from the start of the stream (video time, or wall time for cameras)
    rgb: np.ndarray  # (H, W, 3) uint8


class SourceError(ValueError):
    """A source that cannot be opened; the message says why and what to try."""


def _warn(message: str) -> None:
    print(f"hdes run: warning: {message}", file=sys.stderr, flush=True)


class ImageFiles:
    live = False

    def __init__(self, paths: list[Path]):
        self.paths = paths
        self.fps = None
        self.skipped = 0

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        for path in self.paths:
            bgr, problem = read_image(path)
            if bgr is None:
                self.skipped += 1
                _warn(f"{path}: {problem}, skipped")
                continue
            yield Frame(index, path.name, float(index), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            index += 1


def read_image(path: Path) -> tuple[np.ndarray | None, str]:
    """(H, W, 3) uint8 BGR, or None and why: unreadable, or truncated (a JPEG without its end marker
    would decode with a grey lower part)."""
    try:
        data = path.read_bytes()
    except OSError as error:
        return None, f"cannot be read ({error.strerror})"
    if data[:2] == b"\xff\xd8" and not data.rstrip(b"\x00\r\n ").endswith(b"\xff\xd9"):
        return None, "truncated image (the JPEG stops before its end marker)"
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    return (bgr, "") if bgr is not None else (None, "unreadable image")


class VideoCapture:
    def __init__(self, target, live: bool, description: str):
        self.capture = cv2.VideoCapture(target)
        self.live = live
        self.description = description
        self.skipped = 0
        if not self.capture.isOpened():
            hint = "is it connected, and free? (ls /dev/video*)" if live else "is it a video OpenCV can decode?"
            raise SourceError(f"{description}: could not be opened; {hint}")
        fps = self.capture.get(cv2.CAP_PROP_FPS)
        self.fps = fps if fps and fps > 0 else None

    def __iter__(self) -> Iterator[Frame]:
        index, start, failures = 0, time.perf_counter(), 0
        try:
            while True:
                ok, bgr = self.capture.read()
                if not ok or bgr is None:
                    if self.live and failures < 10:  # a camera may hiccup; one that stays silent has gone
                        failures += 1
                        time.sleep(0.05)
                        continue
                    if self.live:
                        _warn(f"{self.description} stopped delivering frames after {index} frames")
                    return
                failures = 0
                t = time.perf_counter() - start if self.live else index / (self.fps or 30.0)
                yield Frame(index, f"frame_{index:06d}", t, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
                index += 1
        finally:
            self.capture.release()


def open_source(source: str):
    """An iterable of Frames with `.live`, `.fps` (or None) and `.skipped` (unreadable frames)."""
    if source.isdigit():
        return VideoCapture(int(source), True, f"camera {source}")
    path = Path(source)
    if path.is_dir():
        paths = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not paths:
            raise SourceError(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        return ImageFiles(paths)
    if not path.exists():
        raise SourceError(f"{path}: no such file, folder or camera index")
    if path.suffix.lower() in IMAGE_SUFFIXES:
        return ImageFiles([path])
    return VideoCapture(str(path), False, str(path))
