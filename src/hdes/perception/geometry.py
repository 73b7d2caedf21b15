"""Distances from geometry: the floor plane, each person's foot point on it, a human-height prior,
the network's depth rescaled to put its floor on the plane, and their inverse-variance fusion with
the network's depth.

Camera frame: x right, y down, z forward, metres; pixel coordinates (u, v) with pixel centres at
integers, so that a pixel's ray is ((u - cx) / fx, (v - cy) / fy, 1).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..data.format import Intrinsics

#: adult body height (m), the height prior: about 1.70 m +- 0.09 m
PERSON_HEIGHT_M = 1.70

DISTANCE_SOURCES = ("network", "ground_plane", "height_prior", "floor_scale")
HORIZON_MARGIN = 0.02  # rays flatter than this (normal . ray) are taken as not meeting the floor
#: floor pixels for floor_scale: not person, below the horizon, and with the network's depth within
#: this fraction of the plane's (the widths 0.1, 0.2 and 0.3 were compared on the calibration clips)
FLOOR_AGREEMENT = 0.2
MIN_FLOOR_PIXELS = 20  # at the model's resolution: fewer, and the frame has no floor_scale


@dataclass(frozen=True)
class FusionCalibration:
    """How far each distance source is off for one set of weights, as fractions of the distance.

    rel_sigma: robust spread (1.4826 * median absolute deviation of (estimate - truth) / truth); a
    source without one (weights calibrated before the source existed) is measured, not fused.
    rel_bias: median (estimate - truth) / truth, divided out before fusing (0 where absent).
    rel_bias_cut: the same over the person-frames whose box reaches the image's bottom edge (the
    feet out of view, `cut_by_bottom_edge`), divided out there instead of rel_bias: people cut by
    the edge stand near the camera, where the network reads them too near (since sitting 21).
    All are measured by `benchmarks/tracking_fusion.py --calibrate` on the CAD-60-like
    calibration clips (seeds 9200+) with the camera's mounting known, and travel in the
    weights' metadata (and every export of them): they belong to those weights' masks and depth.
    """

    rel_sigma: dict[str, float]
    rel_bias: dict[str, float] = field(default_factory=dict)
    measured_on: str = ""
    rel_bias_cut: dict[str, float] = field(default_factory=dict)

    def corrected(self, source: str, distance_m: float, cut: bool = False) -> float:
        """A source's distance with its measured bias divided out (m); cut: the person's box reaches
        the bottom edge (rel_bias_cut then, where measured)."""
        bias = self.rel_bias_cut.get(source) if cut else None
        return distance_m / (1.0 + (self.rel_bias.get(source, 0.0) if bias is None else bias))

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> FusionCalibration:
        """The calibration a weights file carries; ValueError naming what is wrong."""
        try:
            calibration = FusionCalibration(**data)
            sigma, biases = dict(calibration.rel_sigma), (dict(calibration.rel_bias), dict(calibration.rel_bias_cut))
        except (TypeError, ValueError):
            sigma, biases = {}, ({}, {})
        sigma_ok = "network" in sigma and set(sigma) <= set(DISTANCE_SOURCES) and all(
            _finite(v) and v > 0 for v in sigma.values())
        bias_ok = all(set(bias) <= set(DISTANCE_SOURCES) and all(_finite(v) and abs(v) < 0.5 for v in bias.values())
                      for bias in biases)
        if not (sigma_ok and bias_ok):
            raise ValueError(f"fusion calibration {data!r}: needs a positive rel_sigma for the network and "
                             f"any of {', '.join(DISTANCE_SOURCES[1:])}, and rel_bias and rel_bias_cut within +-0.5; recalibrate the "
                             f"weights with benchmarks/tracking_fusion.py --calibrate")
        return calibration


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def check_camera_height(height_m: float) -> None:
    """ValueError unless height_m is a camera's height above the floor in metres (> 0, finite)."""
    if not (height_m > 0 and math.isfinite(height_m)):
        raise ValueError(f"--camera-height {height_m} is not a height in metres above the floor")


#: For weights that carry no calibration of their own: the spreads measured for the stage-5 weights
#: (shipped in sitting 5), no bias correction; floor_scale, which came later, is not fused with it.
DEFAULT_FUSION = FusionCalibration({"network": 0.114, "ground_plane": 0.071, "height_prior": 0.176},
                                   measured_on="stage-5 weights, no bias correction (the default)")


@dataclass(frozen=True)
class GroundPlane:
    """The floor in the camera frame: the points X (m) with normal . X = height_m.

    normal: unit vector pointing down (towards the floor) in camera coordinates; height_m: the
    camera's height above the floor. source: "given" (mounting), "fitted" or "fitted normal".
    """

    normal: tuple[float, float, float]
    height_m: float
    source: str = "given"

    @staticmethod
    def from_mounting(height_m: float, pitch_deg: float) -> GroundPlane:
        """A level camera height_m above the floor, tilted down by pitch_deg."""
        check_camera_height(height_m)
        if not -90 < pitch_deg < 90:
            raise ValueError(f"--camera-pitch {pitch_deg} is not a pitch in degrees (down is positive)")
        p = math.radians(pitch_deg)
        return GroundPlane((0.0, math.cos(p), math.sin(p)), float(height_m))

    @property
    def pitch_deg(self) -> float:
        """How far the optical axis looks down, degrees."""
        return math.degrees(math.atan2(self.normal[2], self.normal[1]))

    def depth_at(self, u: float, v: float, k: Intrinsics) -> float | None:
        """Camera z (m) of the floor seen at pixel (u, v); None at or above the horizon."""
        along = self._along(u, v, k)
        return self.height_m / along if along > HORIZON_MARGIN else None

    def depth_map(self, k: Intrinsics, hw: tuple[int, int]) -> np.ndarray:
        """(h, w) float32 camera z (m) of the floor at every pixel of an image with intrinsics k; 0 at or
        above the horizon."""
        v, u = np.mgrid[0:hw[0], 0:hw[1]].astype(np.float32)
        along = self._along(u, v, k)
        return np.where(along > HORIZON_MARGIN, self.height_m / np.maximum(along, HORIZON_MARGIN), 0.0
                        ).astype(np.float32)

    def _along(self, u, v, k: Intrinsics):
        """normal . ray of pixel (u, v) (scalars or arrays): how steeply its ray meets the floor."""
        return self.normal[0] * (u - k.cx) / k.fx + self.normal[1] * (v - k.cy) / k.fy + self.normal[2]

    def to_dict(self) -> dict:
        return {"height_m": round(self.height_m, 4), "pitch_deg": round(self.pitch_deg, 2), "source": self.source}


def backproject(depth_m: np.ndarray, k: Intrinsics) -> np.ndarray:
    """(h, w) depth (m) with intrinsics at the same resolution -> (h, w, 3) camera points (m)."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.stack([(u - k.cx) / k.fx * depth_m, (v - k.cy) / k.fy * depth_m, depth_m], axis=-1)


def fit_ground_plane(depth_m: np.ndarray, k: Intrinsics, *, exclude: np.ndarray | None = None,
                     height_m: float | None = None, iterations: int = 80, max_points: int = 2000,
                     seed: int = 0) -> GroundPlane | None:
    """RANSAC plane on the 3D points of the lower 40 % of the image (excluding `exclude`, e.g. people).

    depth_m (h, w) m and k at that resolution. The plane must face the camera from below (its normal
    within 60 degrees of the camera's down axis). With height_m (the known mounting height) only
    the normal is taken from the depth, so the plane keeps the metric scale of the mounting.
    None when too few points agree.
    """
    h = depth_m.shape[0]
    points = backproject(depth_m, k)[int(0.6 * h):]
    keep = points[..., 2] > 0
    if exclude is not None:
        keep &= ~exclude[int(0.6 * h):]
    points = points[keep].astype(np.float64)
    if len(points) < 30:
        return None
    rng = np.random.default_rng(seed)
    if len(points) > max_points:
        points = points[rng.choice(len(points), max_points, replace=False)]
    tolerance = 0.03 + 0.02 * points[:, 2]  # metres: grows with depth like the depth error
    a, b, c = points[rng.integers(0, len(points), (3, iterations))]  # all hypotheses at once: (iterations, 3) each
    normals = np.cross(b - a, c - a)
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = normals / np.maximum(norms, 1e-12) * np.where(normals[:, 1:2] > 0, 1, -1)
    floor_like = (norms[:, 0] > 1e-9) & (normals[:, 1] >= 0.5)  # not a wall or a table edge, nor a degenerate triple
    inliers = np.abs(points @ normals[floor_like].T - np.sum(normals[floor_like] * a[floor_like], axis=1)) \
        < tolerance[:, None]
    counts = inliers.sum(axis=0)
    best, best_count = (inliers[:, int(np.argmax(counts))], int(counts.max())) if len(counts) else (None, 0)
    if best is None or best_count < max(30, 0.15 * len(points)):
        return None
    inliers = points[best]
    for _ in range(3):  # least squares on the inliers, then again on those that fit it well
        centre = inliers.mean(axis=0)
        normal = np.linalg.eigh(np.cov((inliers - centre).T))[1][:, 0]  # least-variance axis (3 x 3, not a full SVD)
        normal = normal * (1 if normal[1] > 0 else -1)
        residual = np.abs((inliers - centre) @ normal)
        inliers = inliers[residual <= max(0.005, 2.5 * 1.4826 * float(np.median(residual)))]
    if height_m is not None:
        return GroundPlane(tuple(float(v) for v in normal), float(height_m), "fitted normal")
    return GroundPlane(tuple(float(v) for v in normal), float(normal @ centre), "fitted")


def cut_by_bottom_edge(bbox: tuple[int, int, int, int], frame_height: int) -> bool:
    """Whether a person's box (x0, y0, x1, y1, frame pixels) reaches the image's bottom edge, so
    that the feet may be out of view."""
    return bbox[3] >= frame_height - 1


def depth_below_foot(depth_m: np.ndarray, foot_px: tuple[float, float], frame_hw: tuple[int, int]) -> float | None:
    """The depth (m) one row of depth_m (any resolution, e.g. the model's) below a foot point given in
    frame pixels (frame_hw (H, W)): where the floor should be, for `foot_distance`; None where unknown (0)."""
    h, w = depth_m.shape
    u, v = foot_px
    value = float(depth_m[min(h - 1, int((v + 0.5) * h / frame_hw[0]) + 1),
                          min(w - 1, max(0, int((u + 0.5) * w / frame_hw[1])))])
    return value if value > 0 else None


def foot_distance(foot_px: tuple[float, float], bbox: tuple[int, int, int, int], plane: GroundPlane,
                  k: Intrinsics, frame_hw: tuple[int, int], floor_depth_m: float | None) -> float | None:
    """Distance (camera z, m) of a person standing on the plane at its lowest mask point.

    foot_px and bbox in frame pixels, k the frame's intrinsics. None when the feet may be cut by
    the image border, or when the floor just below the feet is not where the plane says
    (floor_depth_m: the predicted depth there; None or far off means something hides the feet).
    """
    if cut_by_bottom_edge(bbox, frame_hw[0]):
        return None
    z = plane.depth_at(*foot_px, k)
    if z is None or floor_depth_m is None:
        return None
    below = plane.depth_at(foot_px[0], min(foot_px[1] + 0.02 * frame_hw[0], frame_hw[0] - 1), k)
    if below is None or abs(floor_depth_m - below) > 0.3 * below:
        return None
    return z


def height_prior_distance(foot_px: tuple[float, float], top_px: float, plane: GroundPlane, k: Intrinsics,
                          height_m: float = PERSON_HEIGHT_M) -> float | None:
    """Distance (camera z of the foot point, m) at which an upright person height_m tall, feet at
    foot_px, has the top of the head at image row top_px (frame pixels; only the plane's normal,
    i.e. which way is up, is used)."""
    _, ny, nz = plane.normal
    b = (top_px - k.cy) / k.fy
    denominator = (foot_px[1] - k.cy) / k.fy - b  # the person's image height, normalised units
    if denominator <= 0.01:
        return None
    z = height_m * (ny - b * nz) / denominator  # head = foot point - height_m * normal projects to row top_px
    return z if z > 0 else None


def floor_scale(depth_m: np.ndarray, person_mask: np.ndarray, floor_depth_m: np.ndarray) -> float | None:
    """The factor that puts the network's floor on the known plane: the median of plane / network
    depth over the floor pixels (see FLOOR_AGREEMENT). depth_m, person_mask and floor_depth_m
    (`GroundPlane.depth_map`, 0 above the horizon) are (h, w) at one resolution, depths in metres.
    The network's scale error is largely shared by the whole frame, so a person's network distance
    times this factor is a distance estimate of its own (source floor_scale), also where the feet
    are out of view. None when fewer than MIN_FLOOR_PIXELS floor pixels are seen."""
    seen = ~person_mask & (floor_depth_m > 0) & (depth_m > 0)
    ratio = floor_depth_m[seen] / depth_m[seen]
    ratio = ratio[np.abs(ratio - 1) < FLOOR_AGREEMENT]
    return float(np.median(ratio)) if len(ratio) >= MIN_FLOOR_PIXELS else None


def fuse_distances(estimates: dict[str, float | None], calibration: FusionCalibration = DEFAULT_FUSION,
                   cut: bool = False, floor_scale_with_foot: bool = True) -> tuple[float, float, tuple[str, ...]]:
    """Inverse-variance weighted distance from the available sources.

    estimates: source -> distance (m) or None; sources without a calibrated spread are left out.
    cut: the person's box reaches the image's bottom edge (`FusionCalibration.rel_bias_cut`).
    floor_scale_with_foot: False fuses the network with the foot point's ground_plane alone where
    the foot point agrees with the network, and floor_scale only where it does not or is missing
    (both read the same floor, so fusing them counts it twice): the distance `hdes run` reports.
    True fuses them, the steadier position its tracker matches on (docs/BENCHMARKS.md, sitting 29).
    Each source's measured bias is divided out first, and its standard deviation is
    calibration.rel_sigma[source] times the corrected estimate. The anchor is floor_scale where
    given, else the network: floor_scale is the network's measurement rescaled, so the two are
    never fused together. A source more than 3 standard deviations (of the difference) from the
    anchor is left out: a hidden foot or a bent person, not a measurement.
    Returns (distance_m, its standard deviation in m, the sources used).
    """
    rel_sigma = calibration.rel_sigma
    given = {name: calibration.corrected(name, d, cut) for name, d in estimates.items()
             if d is not None and d > 0 and math.isfinite(d) and name in rel_sigma}
    if not floor_scale_with_foot and {"ground_plane", "floor_scale"} <= given.keys():
        with_foot = fuse_distances({name: d for name, d in estimates.items() if name != "floor_scale"},
                                   calibration, cut)
        if "ground_plane" in with_foot[2]:
            return with_foot
    anchor = "floor_scale" if "floor_scale" in given else "network"
    if anchor == "floor_scale":
        given.pop("network", None)
    if not given:
        raise ValueError("no distance estimate to fuse")

    def combine(names: tuple[str, ...]) -> tuple[float, float]:
        weights = {n: 1 / (rel_sigma[n] * given[n]) ** 2 for n in names}
        total = sum(weights.values())
        return sum(weights[n] * given[n] for n in names) / total, total ** -0.5

    used = tuple(given)
    if anchor in given:  # a geometric source must agree with the anchor
        used = tuple(name for name in given if name == anchor or abs(given[name] - given[anchor])
                     <= 3 * math.hypot(rel_sigma[name] * given[name], rel_sigma[anchor] * given[anchor]))
    distance, sigma = combine(used)
    return distance, sigma, used
