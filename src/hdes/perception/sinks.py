"""Where `hdes run` sends each frame's result: JSON lines, the terminal, an annotated video or
PNGs, a window. A sink is any object with `write(result)` and `close()`; the pipeline calls them
on its writer thread, in frame order, off the critical path."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from ..data.format import Intrinsics
from ..deploy.processing import Prediction
from .geometry import GroundPlane
from .people import Person
from .sources import Frame


@dataclass
class FrameResult:
    """One processed frame, as every sink sees it.

    prediction: at the model's resolution (`prediction.to_frame()` for (H, W)); instances: (h, w)
    int32 person ids (= Person.id) at the prediction's resolution; intrinsics: the frame's camera;
    record: the frame's JSON-lines dict; panel: the annotated (H, 2W, 3) uint8 RGB picture, drawn
    once by the writer when a sink has `draws = True` (else None).
    """

    frame: Frame
    prediction: Prediction
    instances: np.ndarray
    people: list[Person]
    record: dict
    intrinsics: Intrinsics
    plane: GroundPlane | None = None
    fps: float = 0.0
    panel: np.ndarray | None = None
    speed_ms: dict[str, float] = field(default_factory=dict)  # filled by the sinks: draw, encode, write


class Sink(Protocol):
    draws: bool  # True: needs FrameResult.panel

    def write(self, result: FrameResult) -> None: ...

    def close(self) -> None: ...


def _timed(result: FrameResult, stage: str, start: float) -> None:
    result.speed_ms[stage] = result.speed_ms.get(stage, 0.0) + 1000 * (time.perf_counter() - start)


class JsonLinesSink:
    """people.jsonl: one JSON object per frame, flushed after each, so a killed run keeps every frame."""

    draws = False

    def __init__(self, path: Path):
        self.path = path
        self._file = None

    def write(self, result: FrameResult) -> None:
        start = time.perf_counter()
        if self._file is None:  # created with the first frame: a run that processes none leaves nothing
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "x")
        self._file.write(json.dumps(result.record, allow_nan=False) + "\n")
        self._file.flush()
        _timed(result, "write", start)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


class StdoutSink:
    """`--json`: each frame's JSON line on stdout."""

    draws = False

    def write(self, result: FrameResult) -> None:
        start = time.perf_counter()
        print(json.dumps(result.record, allow_nan=False), flush=True)
        _timed(result, "write", start)

    def close(self) -> None:
        pass


class SummarySink:
    """Without --out or --json: one line per frame on the terminal, its people and their distances."""

    draws = False

    def write(self, result: FrameResult) -> None:
        people = ", ".join(
            (f"#{p.track_id}" if p.track_id is not None else f"{p.id}:") + f" {p.distance_m:.2f} m"
            + (f" bearing {p.bearing_deg:+.0f} deg" if abs(p.bearing_deg) >= 0.5 else "")
            + (" TOO CLOSE" if p.too_close else "") for p in result.people)
        print(f"{result.frame.name}: {len(result.people)} people" + (f": {people}" if people else ""), flush=True)

    def close(self) -> None:
        pass


class AnnotatedVideoSink:
    """annotated.mp4 (MPEG-4 part 2): playable once the run ends, cleanly or by Ctrl-C."""

    draws = True

    def __init__(self, path: Path, fps: float):
        self.path, self.fps = path, fps
        self._writer = None

    def write(self, result: FrameResult) -> None:
        start = time.perf_counter()
        bgr = cv2.cvtColor(result.panel, cv2.COLOR_RGB2BGR)
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                           (bgr.shape[1], bgr.shape[0]))
        self._writer.write(bgr)
        _timed(result, "encode", start)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()


class AnnotatedImagesSink:
    """annotated/<name>_<suffix>.png per input image: unique for x.png and x.jpg; never overwrites."""

    draws = True

    def __init__(self, folder: Path):
        self.folder = folder

    def write(self, result: FrameResult) -> None:
        start = time.perf_counter()
        self.folder.mkdir(parents=True, exist_ok=True)
        stem, dot, suffix = result.frame.name.rpartition(".")
        path = self.folder / (f"{stem}_{suffix}.png" if dot else f"{result.frame.name}.png")
        ok, data = cv2.imencode(".png", cv2.cvtColor(result.panel, cv2.COLOR_RGB2BGR))
        _timed(result, "encode", start)
        start = time.perf_counter()
        with open(path, "xb") as file:  # "x": a name seen twice is an error, not an overwrite
            file.write(data.tobytes())
        _timed(result, "write", start)

    def close(self) -> None:
        pass


class WindowSink:
    """`--show`: the annotated frames in a window."""

    draws = True

    def write(self, result: FrameResult) -> None:
        cv2.imshow("hdes", cv2.cvtColor(result.panel, cv2.COLOR_RGB2BGR))
        cv2.waitKey(1)

    def close(self) -> None:
        cv2.destroyAllWindows()
