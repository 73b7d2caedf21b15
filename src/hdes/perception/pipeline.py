"""`hdes run`: capture -> network -> people and tracks -> writing as a four-stage pipeline.

Capture, the network and writing run in their own threads with bounded queues, so that the
network works on the next frame while the main thread finds and tracks the people of this one.
With a live camera the capture thread keeps only the newest frames and a slow writer drops
frames rather than stall capture; with files every frame is processed. Post-processing runs at
the model's resolution; only the sinks that draw get an annotated picture, drawn once per frame
on the writer thread.
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.format import MAX_DEPTH_M, check_writable
from ..deploy.predictor import Predictor
from ..visualize import annotate
from .geometry import GroundPlane
from .people import Person
from .perceive import Perception, PerceptionConfig
from .sinks import (AnnotatedImagesSink, AnnotatedVideoSink, FrameResult, JsonLinesSink, Sink, StdoutSink,
                    SummarySink, WindowSink)
from .sources import Frame, open_source

__all__ = ["RunConfig", "RunSummary", "FrameResult", "Sink", "annotate", "frame_record", "run"]

#: the stages `hdes run --profile` reports, in pipeline order
STAGES = ("decode", "preprocess", "network", "postprocess", "tracking", "draw", "encode", "write")
_END = object()


@dataclass(frozen=True)
class RunConfig:
    out: Path | None = None  # folder for people.jsonl and annotated.mp4 / annotated/*.png (created)
    perception: PerceptionConfig = PerceptionConfig()
    show: bool = False
    json_stdout: bool = False
    max_frames: int | None = None
    video_fps: float = 10.0  # for the annotated video when the source has no rate
    draw: bool = True  # False: JSON lines only, nothing drawn


@dataclass
class RunSummary:
    frames: int = 0
    skipped: int = 0
    dropped: int = 0
    wall_s: float = 0.0
    latencies_ms: list[float] = field(default_factory=list)  # perception per frame: network + people
    outputs: list[str] = field(default_factory=list)  # the files and folders the run wrote (set at its end)
    stage_ms: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))

    @property
    def fps(self) -> float:
        return self.frames / self.wall_s if self.wall_s else 0.0

    @property
    def model_fps(self) -> float:
        return 1000 / float(np.median(self.latencies_ms)) if self.latencies_ms else 0.0

    def profile(self) -> dict[str, float]:
        """Median milliseconds per frame of each stage that ran (STAGES order)."""
        return {stage: float(np.median(self.stage_ms[stage])) for stage in STAGES if self.stage_ms.get(stage)}

    def profile_table(self) -> str:
        rows = [f"{stage:<12} {ms:8.2f} ms" for stage, ms in self.profile().items()]
        return "\n".join(["stage        median per frame", *rows])


def frame_record(frame: Frame, people: list[Person], latency_ms: float, shape,
                 plane: GroundPlane | None = None) -> dict:
    """The JSON-lines record of one frame."""
    return {"frame": frame.index, "source": frame.name, "timestamp_s": round(frame.timestamp_s, 4),
            "latency_ms": round(latency_ms, 2), "width": int(shape[1]), "height": int(shape[0]),
            "ground_plane": plane.to_dict() if plane is not None else None,
            "people": [p.to_dict() for p in people]}


def default_sinks(config: RunConfig, *, video: bool, fps: float) -> list[Sink]:
    """The outputs the options ask for. Refuses an --out that is a file or holds an earlier run."""
    sinks: list[Sink] = []
    if config.json_stdout:
        sinks.append(StdoutSink())
    if config.out is not None:
        out = Path(config.out)
        check_writable(out, "--out", folder_wanted=True)
        earlier = [p.name for p in (out / "people.jsonl", out / "annotated.mp4", out / "annotated") if p.exists()]
        if earlier:
            raise ValueError(f"--out {out}: holds an earlier run's outputs ({', '.join(earlier)}); "
                             "choose another folder or remove them")
        sinks.append(JsonLinesSink(out / "people.jsonl"))
        if config.draw and video:
            sinks.append(AnnotatedVideoSink(out / "annotated.mp4", fps))
            print(f"hdes run: {out / 'annotated.mp4'} becomes playable when the run ends (Ctrl-C included); "
                  "people.jsonl is complete after every frame", file=sys.stderr, flush=True)
        elif config.draw:
            sinks.append(AnnotatedImagesSink(out / "annotated"))
    if config.show:
        sinks.append(WindowSink())
    if not (config.out or config.json_stdout or config.show):
        sinks.append(SummarySink())
    return sinks


class _Writer(threading.Thread):
    """Draws each frame once (if a sink draws) and hands it to every sink, in frame order."""

    def __init__(self, sinks: list[Sink], summary: RunSummary, max_depth_m: float):
        super().__init__(daemon=True)
        self.sinks, self.summary, self.max_depth_m = sinks, summary, max_depth_m
        self.draws = any(getattr(sink, "draws", False) for sink in sinks)
        self.inbox: queue.Queue = queue.Queue(maxsize=32)
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            while (result := self.inbox.get()) is not _END:
                if self.draws:
                    start = time.perf_counter()
                    result.panel = annotate(result.frame.rgb, result.prediction.depth_m, result.instances,
                                            result.people, result.fps, self.max_depth_m)
                    result.speed_ms["draw"] = 1000 * (time.perf_counter() - start)
                for sink in self.sinks:
                    sink.write(result)
                for stage, ms in result.speed_ms.items():
                    self.summary.stage_ms[stage].append(ms)
        except BaseException as error:  # reported by the main thread
            self.error = error
        finally:
            for sink in self.sinks:
                try:
                    sink.close()
                except Exception as error:  # keep closing the others: their files stay valid
                    self.error = self.error or error


def run(source: str, predictor: Predictor, config: RunConfig = RunConfig(), *,
        sinks: list[Sink] | None = None) -> RunSummary:
    """Process a source to the end (or max_frames); outputs stay valid if it stops early.

    sinks: more outputs beside the ones config asks for (objects with write(FrameResult), close()).
    """
    frames = open_source(source)
    summary = RunSummary()
    all_sinks = default_sinks(config, video=not hasattr(frames, "paths"), fps=frames.fps or config.video_fps)
    all_sinks += list(sinks or [])
    perception = Perception(predictor, config.perception)
    writer = _Writer(all_sinks, summary, predictor.info.max_depth_m or MAX_DEPTH_M)
    inbox: queue.Queue = queue.Queue(maxsize=4)
    stop = threading.Event()

    def capture() -> None:
        try:
            iterator = iter(frames)
            count = 0
            while not stop.is_set() and (config.max_frames is None or count < config.max_frames):
                start = time.perf_counter()
                frame = next(iterator, None)
                if frame is None:
                    break
                summary.stage_ms["decode"].append(1000 * (time.perf_counter() - start))
                count += 1
                if frames.live:  # keep the newest frames: never block the camera
                    while inbox.full():
                        try:
                            inbox.get_nowait()
                            summary.dropped += 1
                        except queue.Empty:
                            break
                inbox.put(frame)
        except BaseException as error:
            inbox.put(error)
        finally:
            inbox.put(_END)

    predicted: queue.Queue = queue.Queue(maxsize=2)

    def network() -> None:  # a frame ahead of the main thread; the backends release the GIL while they run
        try:
            while (item := inbox.get()) is not _END and not stop.is_set():
                if isinstance(item, BaseException):
                    predicted.put(item)
                    return
                tick = time.perf_counter()
                prediction = perception.predict(item.rgb)
                predicted.put((item, prediction, time.perf_counter() - tick))
        except BaseException as error:
            predicted.put(error)
        finally:
            predicted.put(_END)

    threads = [threading.Thread(target=target, daemon=True) for target in (capture, network)]
    start = time.perf_counter()
    for thread in threads:
        thread.start()
    writer.start()
    try:
        while (item := predicted.get()) is not _END:
            if isinstance(item, BaseException):
                raise item
            if writer.error:
                raise writer.error
            frame, prediction, network_s = item
            tick = time.perf_counter()
            perceived = perception.interpret(prediction, frame.timestamp_s)
            latency = (time.perf_counter() - tick + network_s) * 1000
            summary.latencies_ms.append(latency)
            for stage, ms in perceived.speed_ms.items():
                summary.stage_ms[stage].append(ms)
            summary.frames += 1
            record = frame_record(frame, perceived.people, latency, frame.rgb.shape, perceived.plane)
            result = FrameResult(frame, perceived.prediction, perceived.instances, perceived.people, record,
                                 perception.intrinsics, perceived.plane,
                                 summary.frames / (time.perf_counter() - start))
            if frames.live and writer.inbox.full():
                summary.dropped += 1
            else:
                writer.inbox.put(result)
    except KeyboardInterrupt:
        print("hdes run: interrupted; outputs so far are complete", file=sys.stderr)
    finally:
        stop.set()
        _end_threads(threads, inbox, predicted)
        writer.inbox.put(_END)
        writer.join()
        summary.wall_s = time.perf_counter() - start
        summary.skipped = frames.skipped
        # what the sinks wrote: a sink that got no frame leaves nothing
        summary.outputs = [str(where) for where in (getattr(s, "path", None) or getattr(s, "folder", None)
                                                    for s in all_sinks) if where and Path(where).exists()]
    if writer.error:
        raise writer.error
    return summary


def _end_threads(threads: list[threading.Thread], inbox: queue.Queue, predicted: queue.Queue,
                 timeout_s: float = 5.0) -> None:
    """Wait (up to timeout_s: a camera that never answers is left behind) for capture and the
    network to end once `stop` is set, emptying the queues they may be blocked on: a thread still in
    native code (a decoder, the backend) when the interpreter exits aborts the process."""
    deadline = time.monotonic() + timeout_s
    while any(thread.is_alive() for thread in threads) and time.monotonic() < deadline:
        for waiting in (inbox, predicted):
            try:
                while True:
                    waiting.get_nowait()
            except queue.Empty:
                pass
        try:
            inbox.put_nowait(_END)  # wakes the network thread if it waits for a frame
        except queue.Full:
            pass
        for thread in threads:
            thread.join(timeout=0.02)
