"""rerun recordings of `hdes run`: open them with `rerun out.rrd` (needs `pip install 'hdes[rerun]'`).

    world                   camera optical frame (x right, y down, z forward), metres
    world/camera            Pinhole: the intrinsics the people were measured with
    world/camera/image      the frame (JPEG)
    world/camera/depth      DepthImage, metres
    world/camera/people     Boxes2D labelled "<track>: <distance> m"
    world/people/points     each person's 3D points, one colour per person
    world/people/centroids  each person's 3D centroid, labelled
    distance/<track>        Scalars: each person's distance over time

Timelines: `frame` (the source's frame index) and `time` (the source's timestamp).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import cv2
import numpy as np

from ..data.format import Intrinsics, check_writable
from ..perception.geometry import backproject
from ..visualize import INSTANCE_COLOURS

MAX_POINTS = 20_000  # 3D points per frame, all people together


def _rerun():
    try:
        import rerun
    except ImportError:
        raise ImportError("rerun recordings need the rerun-sdk package: pip install 'hdes[rerun]'") from None
    return rerun


def person_key(person: dict) -> int:
    """The person's track id when the run tracks, else its id in the frame."""
    return person["id"] if person.get("track_id") is None else int(person["track_id"])


def _colours(keys) -> np.ndarray:
    return INSTANCE_COLOURS[(np.asarray(keys, int) - 1) % (len(INSTANCE_COLOURS) - 1) + 1]


def person_points(depth_m: np.ndarray, instances: np.ndarray, intrinsics: Intrinsics,
                  max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Back-project person pixels: depth_m (H, W) metres, instances (H, W) ids (0 = none) ->
    points (N, 3) metres in the camera frame and their ids (N,), on a pixel grid thinned to <= max_points."""
    valid = (instances > 0) & (depth_m > 0)
    stride = max(1, int(np.ceil(np.sqrt(valid.sum() / max_points))))
    thinned = np.zeros_like(valid)
    thinned[::stride, ::stride] = valid[::stride, ::stride]
    return backproject(np.asarray(depth_m, np.float32), intrinsics)[thinned], instances[thinned]


class RerunRecording:
    """Writes frames to an .rrd file: `write_frame(...)` per frame (or `write(FrameResult)` as a sink
    of `hdes run`), then `close()`. The file appears at `path` when closed (`<path>.partial` until then);
    an existing file is replaced then."""

    draws = False

    def __init__(self, path: str | Path, *, jpeg_quality: int = 90):
        self.rr = _rerun()
        self.path = Path(path)
        if self.path.is_dir():
            raise IsADirectoryError(f"--rerun {self.path}: is a folder; give a file name such as out.rrd")
        if self.path.exists():
            raise FileExistsError(f"--rerun {self.path}: already exists; give a new path (recordings are never "
                                  "overwritten)")
        check_writable(self.path, "--rerun")
        self._partial = self.path.with_name(self.path.name + ".partial")
        self.jpeg_quality = jpeg_quality
        self.stream = None  # opened with the first frame: a run that processes none leaves nothing
        self.frames = 0

    def write(self, result) -> None:
        """One `hdes.perception.sinks.FrameResult`."""
        self.write_frame(result.frame.index, result.frame.timestamp_s, result.frame.rgb, result.prediction.depth_m,
                         result.instances, result.intrinsics, result.record["people"])

    def write_frame(self, index: int, timestamp_s: float, rgb: np.ndarray, depth_m: np.ndarray,
                    instances: np.ndarray, intrinsics: Intrinsics, people: list[dict]) -> None:
        """rgb (H, W, 3) uint8 and its intrinsics (pixels); depth_m (h, w) metres and instances (h, w) ids of
        `people` (the JSON lines' person dicts) at any one resolution (the model's)."""
        rr = self.rr
        if self.stream is None:
            self.stream = rr.RecordingStream("hdes", recording_id=str(uuid.uuid4()))
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.stream.save(self._partial)
            self.stream.log("world", rr.ViewCoordinates.RDF, static=True)
        log = self.stream.log
        self.stream.set_time("frame", sequence=int(index))
        self.stream.set_time("time", duration=float(timestamp_s))
        height, width = rgb.shape[:2]
        log("world/camera", rr.Pinhole(focal_length=[intrinsics.fx, intrinsics.fy],
                                       principal_point=[intrinsics.cx, intrinsics.cy], width=width, height=height))
        log("world/camera/image", rr.Image(rgb).compress(jpeg_quality=self.jpeg_quality))
        depth_frame = cv2.resize(np.asarray(depth_m, np.float32), (width, height), interpolation=cv2.INTER_NEAREST)
        log("world/camera/depth", rr.DepthImage(depth_frame, meter=1.0))
        keys = [person_key(p) for p in people]
        labels = [f"{key}: {p['distance_m']:.2f} m" + (" TOO CLOSE" if p["too_close"] else "")
                  for key, p in zip(keys, people)]
        boxes = np.array([p["bbox"] for p in people], np.float32).reshape(-1, 4)
        log("world/camera/people", rr.Boxes2D(array=boxes, array_format=rr.Box2DFormat.XYXY, labels=labels,
                                              colors=_colours(keys)))
        h, w = depth_m.shape
        points, ids = person_points(depth_m, instances, intrinsics.scaled(w / width, h / height))
        key_of_id = np.zeros(max([int(instances.max(initial=0))] + [p["id"] for p in people]) + 1, int)
        for key, person in zip(keys, people):
            key_of_id[person["id"]] = key
        log("world/people/points", rr.Points3D(points, colors=_colours(key_of_id[ids]), radii=0.01))
        log("world/people/centroids", rr.Points3D(np.array([p["centroid_m"] for p in people], np.float32)
                                                  .reshape(-1, 3), labels=labels, colors=_colours(keys), radii=0.05))
        for key, person in zip(keys, people):
            log(f"distance/{key}", rr.Scalars(person["distance_m"]))
        self.frames += 1

    def close(self) -> None:
        if self.stream is None:
            return
        stream, self.stream = self.stream, None
        stream.flush()
        stream.disconnect()
        os.replace(self._partial, self.path)
