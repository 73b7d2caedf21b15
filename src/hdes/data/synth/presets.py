"""Synthetic dataset presets mirroring the paper's three datasets (shared/paper/README.md)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..format import Intrinsics
from .sensor import DepthSensor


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
    sequence_length: int = 20
    frame_dt_s: float = 0.1

    def intrinsics(self) -> Intrinsics:
        return Intrinsics(self.focal_px, self.focal_px, (self.width - 1) / 2, (self.height - 1) / 2)

    def at_size(self, width: int | None, height: int | None) -> SynthPreset:
        """The same camera at another resolution (focal length scaled with the width)."""
        width, height = width or self.width, height or self.height
        return replace(self, width=width, height=height, focal_px=self.focal_px * width / self.width)


PRESETS: dict[str, SynthPreset] = {
    # Kinect v1, 320x240, f = 1 / 3.8605e-3 px
    "cad60": SynthPreset("cad60", 320, 240, 259.0, 9.757, (1, 1), ("room",), DepthSensor(max_range_m=9.757)),
    "cad120": SynthPreset("cad120", 640, 480, 525.0, 12.4, (1, 1), ("room",), DepthSensor(max_range_m=12.4)),
    # Kinect v2: less noise, 8 m range, lab and corridor scenes with several people
    "epfl": SynthPreset("epfl", 512, 424, 365.0, 8.0, (1, 5), ("lab", "corridor"),
                        DepthSensor(max_range_m=8.0, noise_base_m=0.001, noise_quad=0.0008),
                        person_distance_m=(1.5, 7.0)),
}


def get_preset(name: str) -> SynthPreset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of: {', '.join(PRESETS)}") from None
