"""Synthetic dataset presets mirroring the paper's three datasets (docs/PAPER_NOTES.md)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ...cameras import CAMERAS
from ..format import Intrinsics
from .sensor import DepthSensor

#: what the people do: "random" placement and activities, or "approach" (one walks up to the camera,
#: another crosses the room)
SCENARIOS = ("random", "approach")
#: how people's ages and heights are drawn: "uniform" (anny's dials uniform, the sets rendered before
#: sitting 22) or "who" (`bodies.who_calibrated`)
BODY_HEIGHTS = ("uniform", "who")


@dataclass(frozen=True)
class SynthPreset:
    name: str
    width: int
    height: int
    focal_px: float  # at (width, height); principal point at the centre
    max_depth_m: float
    people: tuple[int, int]  # min, max people per sequence
    room_kinds: tuple[str, ...]
    sensor: DepthSensor
    person_distance_m: tuple[float, float] = (1.0, 4.5)
    camera_height_m: tuple[float, float] = (0.8, 2.2)
    sequence_length: int = 20
    frame_dt_s: float = 0.1

    def intrinsics(self) -> Intrinsics:
        return Intrinsics(self.focal_px, self.focal_px, (self.width - 1) / 2, (self.height - 1) / 2)

    def at_size(self, width: int | None, height: int | None) -> SynthPreset:
        """The same camera at another resolution (focal length scaled with the width)."""
        width, height = width or self.width, height or self.height
        return replace(self, width=width, height=height, focal_px=self.focal_px * width / self.width)


def _camera(name: str) -> tuple[str, int, int, float, float]:
    c = CAMERAS[name]
    return c.name, c.width, c.height, c.focal_px, c.max_depth_m


PRESETS: dict[str, SynthPreset] = {
    # camera, resolution and range from hdes.cameras.CAMERAS
    "cad60": SynthPreset(*_camera("cad60"), (1, 1), ("room",), DepthSensor(max_range_m=CAMERAS["cad60"].max_depth_m)),
    "cad120": SynthPreset(*_camera("cad120"), (1, 1), ("room",),
                          DepthSensor(max_range_m=CAMERAS["cad120"].max_depth_m)),
    # Kinect v2: less noise, 8 m range, lab and corridor scenes with several people
    "epfl": SynthPreset(*_camera("epfl"), (1, 5), ("lab", "corridor"),
                        DepthSensor(max_range_m=CAMERAS["epfl"].max_depth_m, noise_base_m=0.001, noise_quad=0.0008),
                        person_distance_m=(1.5, 7.0)),
    # a robot's camera: 30-70 cm above the floor, 90 deg wide, 1-3 people in rooms, labs and corridors
    "robot": SynthPreset(*_camera("robot"), (1, 3), ("room", "lab", "corridor"),
                         DepthSensor(min_range_m=0.3, max_range_m=CAMERAS["robot"].max_depth_m),
                         person_distance_m=(0.6, 6.0), camera_height_m=(0.3, 0.7)),
}


def get_preset(name: str) -> SynthPreset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of: {', '.join(PRESETS)}") from None
