"""The depth cameras of the paper's datasets: resolution, focal length and depth range.

The one camera table: synthetic presets, importers and `hdes run --camera` read it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .data.format import Intrinsics


@dataclass(frozen=True)
class Camera:
    """A pinhole depth camera; principal point at the image centre."""

    name: str
    width: int  # pixels
    height: int
    focal_px: float  # at (width, height)
    max_depth_m: float  # farthest depth the sensor reports

    def intrinsics(self, width: int | None = None, height: int | None = None) -> Intrinsics:
        """Intrinsics at another resolution: the focal length scales with the width."""
        width, height = width or self.width, height or self.height
        f = self.focal_px * width / self.width
        return Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2)


CAMERAS: dict[str, Camera] = {
    # Kinect v1 at 320x240: the SDK's inverse focal length 3.8605e-3 px^-1 gives f = 259 px
    "cad60": Camera("cad60", 320, 240, 259.0, 9.757),
    "cad120": Camera("cad120", 640, 480, 525.0, 12.4),  # Kinect v1 at 640x480
    "epfl": Camera("epfl", 512, 424, 365.0, 8.0),  # Kinect v2 depth
    "robot": Camera("robot", 640, 480, 320.0, 10.0),  # a wide (90 deg) camera low on a mobile robot
}
DEFAULT_CAMERA = "cad60"  # the shipped model's camera


def get_camera(name: str) -> Camera:
    try:
        return CAMERAS[name]
    except KeyError:
        raise ValueError(f"unknown camera {name!r}; choose one of: {', '.join(CAMERAS)}") from None
