"""ROS 2 bags of `hdes run`, built from numpy with `rosbags` (no ROS install, no cv_bridge).

    /camera/image_raw     sensor_msgs/msg/Image       rgb8
    /camera/camera_info   sensor_msgs/msg/CameraInfo  the intrinsics the people were measured with
    /hdes/depth           sensor_msgs/msg/Image       32FC1, metres (0 = unknown)
    /hdes/person_mask     sensor_msgs/msg/Image       mono8, 255 = person
    /hdes/people          hdes_msgs/msg/PersonArray   the JSON lines' people, nearest first

Every message of a frame carries the source's timestamp (header.stamp and the bag's receive time).
`out.mcap` gives one MCAP file (Foxglove, `ros2 bag play out.mcap`); any other path a rosbag2
folder in sqlite3 (`ros2 bag play out/`).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np

from ..data.format import Intrinsics, check_writable

#: the hdes_msgs .msg files (the colcon package ros/hdes_msgs/ in the repository)
MSG_DIR = Path(__file__).resolve().parent / "msg"
FRAME_ID = "camera_optical_frame"  # REP 103: x right, y down, z forward
TOPICS = {
    "image": ("/camera/image_raw", "sensor_msgs/msg/Image"),
    "camera_info": ("/camera/camera_info", "sensor_msgs/msg/CameraInfo"),
    "depth": ("/hdes/depth", "sensor_msgs/msg/Image"),
    "person_mask": ("/hdes/person_mask", "sensor_msgs/msg/Image"),
    "people": ("/hdes/people", "hdes_msgs/msg/PersonArray"),
}


def _rosbags():
    try:
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError:
        raise ImportError("ROS 2 bags need the rosbags package: pip install 'hdes[ros]'") from None
    return rosbags.rosbag2, rosbags.typesys


def hdes_typestore():
    """A ROS 2 (Jazzy) typestore with hdes_msgs registered from MSG_DIR."""
    _, typesys = _rosbags()
    store = typesys.get_typestore(typesys.Stores.ROS2_JAZZY)
    types = {}
    for name in ("Person", "PersonArray"):
        types.update(typesys.get_types_from_msg((MSG_DIR / f"{name}.msg").read_text(), f"hdes_msgs/msg/{name}"))
    store.register(types)
    return store


class BagWriter:
    """Writes frames to a rosbag2: `write_frame(...)` per frame (or `write(FrameResult)` as a sink of
    `hdes run`), then `close()`.

    path: `*.mcap` for one MCAP file, anything else for a rosbag2 folder (sqlite3). Refuses an
    existing path. Nothing is created before the first frame; an MCAP file appears at `path` when
    closed (written in `.<name>.partial/` beside it until then).
    """

    draws = False

    def __init__(self, path: str | Path, *, frame_id: str = FRAME_ID):
        self._rosbag2 = _rosbags()[0]
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"--bag {self.path}: already exists; give a new path (bags are never overwritten)")
        check_writable(self.path, "--bag")
        self.mcap = self.path.suffix.lower() == ".mcap"
        self.frame_id = frame_id
        self.store = hdes_typestore()
        self._target = self.path.with_name(f".{self.path.name}.partial") if self.mcap else self.path
        self._bag = None
        self.frames = 0

    def _open(self) -> None:
        rosbag2 = self._rosbag2
        if self.mcap and self._target.exists():
            shutil.rmtree(self._target)  # left by a run that was killed
        self._target.parent.mkdir(parents=True, exist_ok=True)
        plugin = rosbag2.StoragePlugin.MCAP if self.mcap else rosbag2.StoragePlugin.SQLITE3
        self._bag = rosbag2.Writer(self._target, version=9, storage_plugin=plugin)
        self._bag.open()
        self._connections = {key: self._bag.add_connection(topic, msgtype, typestore=self.store)
                             for key, (topic, msgtype) in TOPICS.items()}

    def write(self, result) -> None:
        """One `hdes.perception.sinks.FrameResult`: depth and mask at the frame's size, with its intrinsics."""
        full = result.prediction.to_frame()
        self.write_frame(result.frame.timestamp_s, result.frame.rgb, full.depth_m, full.person_mask,
                         result.intrinsics, result.record["people"])

    def write_frame(self, timestamp_s: float, rgb: np.ndarray, depth_m: np.ndarray, person_mask: np.ndarray,
                    intrinsics: Intrinsics, people: list[dict]) -> None:
        """One frame: rgb (H, W, 3) uint8, depth_m (H, W) metres, person_mask (H, W) bool (same size as the
        depth), intrinsics in pixels of depth_m, people as the JSON lines' person dicts."""
        if self._bag is None:
            self._open()
        types = self.store.types
        nanoseconds = round(timestamp_s * 1e9)
        header = types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9),
            frame_id=self.frame_id)
        mask = np.where(np.asarray(person_mask, bool), np.uint8(255), np.uint8(0))
        messages = {
            "image": self._image(header, np.asarray(rgb, np.uint8), "rgb8"),
            "camera_info": self._camera_info(header, intrinsics, depth_m.shape),
            "depth": self._image(header, np.asarray(depth_m, "<f4"), "32FC1"),
            "person_mask": self._image(header, mask, "mono8"),
            "people": types["hdes_msgs/msg/PersonArray"](header=header, people=[self._person(p) for p in people]),
        }
        for key, message in messages.items():
            self._bag.write(self._connections[key], nanoseconds,
                            self.store.serialize_cdr(message, TOPICS[key][1]))
        self.frames += 1

    def close(self) -> None:
        if self._bag is None:
            return
        bag, self._bag = self._bag, None
        bag.close()
        if self.mcap:
            (mcap_file,) = self._target.glob("*.mcap")
            mcap_file.replace(self.path)
            shutil.rmtree(self._target)

    def _image(self, header, array: np.ndarray, encoding: str):
        array = np.ascontiguousarray(array)
        height, width = array.shape[:2]
        return self.store.types["sensor_msgs/msg/Image"](
            header=header, height=height, width=width, encoding=encoding, is_bigendian=0,
            step=array.strides[0], data=array.view(np.uint8).reshape(-1))

    def _camera_info(self, header, k: Intrinsics, shape: tuple[int, ...]):
        types = self.store.types
        return types["sensor_msgs/msg/CameraInfo"](
            header=header, height=shape[0], width=shape[1], distortion_model="plumb_bob",
            d=np.zeros(5), k=np.array([k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1], float), r=np.eye(3).reshape(-1),
            p=np.array([k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0], float), binning_x=0, binning_y=0,
            roi=types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                          do_rectify=False))

    def _person(self, person: dict):
        """A JSON-lines person dict -> hdes_msgs/msg/Person (None -> NaN, or -1 for track_id)."""
        types = self.store.types
        number = lambda key: math.nan if person.get(key) is None else float(person[key])  # noqa: E731
        track_id = person.get("track_id")
        return types["hdes_msgs/msg/Person"](
            id=int(person["id"]), track_id=-1 if track_id is None else int(track_id),
            distance_m=number("distance_m"), distance_raw_m=number("distance_raw_m"),
            distance_sources=list(person.get("distance_sources", [])), nearest_m=number("nearest_m"),
            centroid=types["geometry_msgs/msg/Point"](*map(float, person["centroid_m"])),
            bearing_deg=number("bearing_deg"), radial_velocity_mps=number("radial_velocity_mps"),
            time_to_contact_s=number("time_to_contact_s"), track_age_frames=int(person.get("track_age_frames", 0)),
            bbox=np.array(person["bbox"], np.uint32), pixels=int(person["pixels"]),
            too_close=bool(person["too_close"]))
