"""`hdes run`: capture -> inference -> writing as a three-stage pipeline.

Capture and writing run in their own threads with bounded queues. With a live camera the
capture thread keeps only the newest frames and a slow writer drops annotated frames rather
than stall capture; with files every frame is processed.
"""

from __future__ import annotations

import json
import queue
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..data.format import MAX_DEPTH_M
from ..deploy.predictor import Predictor
from ..visualize import INSTANCE_COLOURS, colorize_depth, overlay_instances
from .people import Person, find_people, intrinsics_for
from .sources import Frame, open_source

_END = object()


@dataclass(frozen=True)
class RunConfig:
    out: Path | None = None
    warn_distance_m: float | None = None
    intrinsics: tuple[float, float, float, float] | None = None
    hfov_deg: float | None = None
    camera: str = "cad60"  # intrinsics preset when neither intrinsics nor hfov_deg is given
    show: bool = False
    json_stdout: bool = False
    max_frames: int | None = None
    video_fps: float = 10.0  # for the annotated video when the source has no rate


@dataclass
class RunSummary:
    frames: int = 0
    skipped: int = 0
    dropped: int = 0
    wall_s: float = 0.0
    latencies_ms: list[float] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return self.frames / self.wall_s if self.wall_s else 0.0

    @property
    def model_fps(self) -> float:
        return 1000 / float(np.median(self.latencies_ms)) if self.latencies_ms else 0.0


def frame_record(frame: Frame, people: list[Person], latency_ms: float, shape) -> dict:
    return {"frame": frame.index, "source": frame.name, "timestamp_s": round(frame.timestamp_s, 4),
            "latency_ms": round(latency_ms, 2), "width": int(shape[1]), "height": int(shape[0]),
            "people": [p.to_dict() for p in people]}


def annotate(rgb: np.ndarray, depth_m: np.ndarray, instances: np.ndarray, people: list[Person], fps: float,
             max_depth_m: float = MAX_DEPTH_M) -> np.ndarray:
    """RGB with person masks, boxes and distances | colourised depth. (H, 2W, 3) uint8 RGB."""
    left = overlay_instances(rgb, instances.astype(np.int32))
    right = colorize_depth(depth_m, max_depth_m)
    scale = max(0.35, rgb.shape[0] / 600)
    for person in people:
        x0, y0, x1, y1 = person.bbox
        colour = (255, 0, 0) if person.too_close else tuple(int(c) for c in INSTANCE_COLOURS[
            (person.id - 1) % (len(INSTANCE_COLOURS) - 1) + 1])
        for panel in (left, right):
            cv2.rectangle(panel, (x0, y0), (x1 - 1, y1 - 1), colour, 1 if not person.too_close else 2)
        label = f"{person.id}: {person.distance_m:.2f} m" + (" TOO CLOSE" if person.too_close else "")
        cv2.putText(left, label, (x0, max(12, y0 - 4)), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(left, label, (x0, max(12, y0 - 4)), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)
    cv2.putText(left, f"{fps:.1f} FPS", (4, rgb.shape[0] - 6), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                cv2.LINE_AA)
    return np.concatenate([left, right], axis=1)


class _Writer(threading.Thread):
    """Annotates and writes frames: the annotated video or PNGs, and people.jsonl (flushed per frame)."""

    def __init__(self, config: RunConfig, video: bool, fps: float, max_depth_m: float):
        super().__init__(daemon=True)
        self.config, self.video, self.fps, self.max_depth_m = config, video, fps, max_depth_m
        self.inbox: queue.Queue = queue.Queue(maxsize=32)
        self.error: BaseException | None = None
        self.outputs: list[str] = []
        self._writer = None
        self._jsonl = None
        if config.out:
            config.out.mkdir(parents=True, exist_ok=True)
            self._jsonl = open(config.out / "people.jsonl", "w")
            self.outputs.append(str(config.out / "people.jsonl"))

    def run(self) -> None:
        try:
            while (item := self.inbox.get()) is not _END:
                self._write(*item)
        except BaseException as error:  # reported by the main thread
            self.error = error
        finally:
            self._close()

    def _write(self, frame: Frame, prediction, instances, people, record, fps) -> None:
        if self._jsonl:
            self._jsonl.write(json.dumps(record) + "\n")
            self._jsonl.flush()
        if self.config.json_stdout:
            print(json.dumps(record), flush=True)
        if not (self.config.out or self.config.show):
            return
        panel = annotate(frame.rgb, prediction.depth_m, instances, people, fps, self.max_depth_m)
        bgr = cv2.cvtColor(panel, cv2.COLOR_RGB2BGR)
        if self.config.out and self.video:
            if self._writer is None:
                path = self.config.out / "annotated.mp4"
                self._writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps,
                                               (bgr.shape[1], bgr.shape[0]))
                self.outputs.append(str(path))
            self._writer.write(bgr)
        elif self.config.out:
            folder = self.config.out / "annotated"
            folder.mkdir(exist_ok=True)
            cv2.imwrite(str(folder / f"{frame.name}.png"), bgr)
            if str(folder) not in self.outputs:
                self.outputs.append(str(folder))
        if self.config.show:
            cv2.imshow("hdes", bgr)
            cv2.waitKey(1)

    def _close(self) -> None:
        if self._writer is not None:
            self._writer.release()
        if self._jsonl:
            self._jsonl.close()


def run(source: str, predictor: Predictor, config: RunConfig = RunConfig()) -> RunSummary:
    """Process a source to the end (or max_frames); outputs stay valid if it stops early."""
    frames = open_source(source)
    summary = RunSummary()
    writer = _Writer(config, video=not hasattr(frames, "paths"), fps=frames.fps or config.video_fps,
                     max_depth_m=predictor.info.max_depth_m)
    inbox: queue.Queue = queue.Queue(maxsize=4)
    stop = threading.Event()

    def capture() -> None:
        try:
            for count, frame in enumerate(frames):
                if stop.is_set() or (config.max_frames is not None and count >= config.max_frames):
                    break
                if frames.live:  # keep the newest frames: never block the camera
                    while inbox.full():
                        try:
                            inbox.get_nowait()
                            summary.dropped += 1
                        except queue.Empty:
                            break
                    inbox.put(frame)
                else:
                    inbox.put(frame)
        except BaseException as error:
            inbox.put(error)
        finally:
            inbox.put(_END)

    reader = threading.Thread(target=capture, daemon=True)
    start = time.perf_counter()
    reader.start()
    writer.start()
    fps = 0.0
    intrinsics = None
    try:
        while (item := inbox.get()) is not _END:
            if isinstance(item, BaseException):
                raise item
            if writer.error:
                raise writer.error
            tick = time.perf_counter()
            prediction = predictor.predict(item.rgb)
            if intrinsics is None:
                h, w = item.rgb.shape[:2]
                intrinsics = intrinsics_for(w, h, intrinsics=config.intrinsics, hfov_deg=config.hfov_deg,
                                            camera=config.camera)
            people, instances = find_people(prediction.depth_m, prediction.person_mask, intrinsics,
                                            warn_distance_m=config.warn_distance_m)
            latency = (time.perf_counter() - tick) * 1000
            summary.latencies_ms.append(latency)
            summary.frames += 1
            fps = summary.frames / (time.perf_counter() - start)
            record = frame_record(item, people, latency, item.rgb.shape)
            if frames.live and writer.inbox.full():
                summary.dropped += 1
            else:
                writer.inbox.put((item, prediction, instances, people, record, fps))
    except KeyboardInterrupt:
        print("hdes run: interrupted; outputs so far are complete", file=sys.stderr)
    finally:
        stop.set()
        writer.inbox.put(_END)
        writer.join()
        summary.wall_s = time.perf_counter() - start
        summary.skipped = frames.skipped
        summary.outputs = writer.outputs
    if writer.error:
        raise writer.error
    return summary
