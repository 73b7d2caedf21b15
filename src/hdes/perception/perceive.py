"""Frame by frame: the network's prediction -> people -> distances fused with geometry -> tracks
and warnings. The per-frame core of `hdes run`, usable alone from Python:

    perception = Perception(hdes.Predictor(), PerceptionConfig(camera_height_m=1.2))
    for timestamp_s, rgb in frames:                     # (H, W, 3) uint8, in time order
        people = perception(rgb, timestamp_s).people    # track ids, fused + smoothed distances
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..cameras import DEFAULT_CAMERA
from ..deploy.processing import Prediction
from .geometry import (DEFAULT_FUSION, DISTANCE_SOURCES, FusionCalibration, GroundPlane, check_camera_height,
                       cut_by_bottom_edge, depth_below_foot, fit_ground_plane, floor_scale, foot_distance,
                       fuse_distances, height_prior_distance)
from .people import PeopleConfig, Person, find_people, intrinsics_for
from .tracking import PersonTracker, TrackerConfig


@dataclass(frozen=True)
class PerceptionConfig:
    intrinsics: tuple[float, float, float, float] | None = None  # fx, fy, cx, cy of the frames, pixels
    hfov_deg: float | None = None  # or a horizontal field of view
    camera: str = DEFAULT_CAMERA  # or a camera preset (hdes.cameras)
    camera_height_m: float | None = None  # mounting height above the floor
    camera_pitch_deg: float | None = None  # mounting tilt, down positive; fitted from the depth when None
    warn_distance_m: float | None = None  # flag people nearer than this ...
    warn_ttc_s: float | None = None  # ... or about to be (time to contact below this)
    people: PeopleConfig = PeopleConfig()  # what in the person mask is a person
    # the distance sources fused (all are measured and reported): the height prior is left out
    # by default because fusing it raised the error on the development clips (its errors follow the
    # foot point's, like the ground plane's, plus the unknown body height and posture: docs/BENCHMARKS.md)
    fuse_sources: tuple[str, ...] = ("network", "ground_plane", "floor_scale")
    track: bool = True
    tracker: TrackerConfig = TrackerConfig()
    refit_every: int = 10  # frames between floor-plane fits (the camera is assumed mounted)


@dataclass
class Perceived:
    """One frame's result: the prediction (model resolution), instance ids (h, w) int32 matching
    Person.id, the people, the floor plane in use (or None) and the time of each stage (ms)."""

    prediction: Prediction
    instances: np.ndarray
    people: list[Person]
    plane: GroundPlane | None
    speed_ms: dict[str, float] = field(default_factory=dict)


class Perception:
    """predictor + camera + floor + tracker, fed one frame at a time."""

    def __init__(self, predictor, config: PerceptionConfig = PerceptionConfig()):
        self.predictor, self.config = predictor, config
        self.tracker = PersonTracker(config.tracker) if config.track else None
        self.intrinsics = None
        intrinsics_for(2, 2, intrinsics=config.intrinsics, hfov_deg=config.hfov_deg, camera=config.camera)  # fail now
        if config.camera_height_m is not None:
            check_camera_height(config.camera_height_m)
        self.plane: GroundPlane | None = None
        self._floor: tuple[GroundPlane, np.ndarray] | None = None  # the plane and its depth map (model resolution)
        if config.camera_height_m is not None and config.camera_pitch_deg is not None:
            self.plane = GroundPlane.from_mounting(config.camera_height_m, config.camera_pitch_deg)
        elif config.camera_pitch_deg is not None:
            raise ValueError("--camera-pitch needs --camera-height (the floor's distance below the camera)")
        if "network" not in config.fuse_sources or not set(config.fuse_sources) <= set(DISTANCE_SOURCES):
            raise ValueError(f"--fuse {','.join(config.fuse_sources)}: give network and any of "
                             f"{', '.join(DISTANCE_SOURCES[1:])}, comma separated")
        self._frames = 0
        self.fusion = fusion_calibration(predictor)
        self._depth_predictor = _trained_size_twin(predictor)

    def __call__(self, rgb: np.ndarray, timestamp_s: float) -> Perceived:
        """One (H, W, 3) uint8 frame, taken at timestamp_s (s), in time order."""
        return self.interpret(self.predict(rgb), timestamp_s)

    def predict(self, rgb: np.ndarray) -> Prediction:
        """The network's part alone (no state but the camera, fixed by the first frame): `hdes run`
        runs it in its own thread, a frame ahead of `interpret`. At an input larger than the model's
        trained one, the person mask comes from that input and the depth from the trained size."""
        c = self.config
        if self.intrinsics is None:
            self.intrinsics = intrinsics_for(rgb.shape[1], rgb.shape[0], intrinsics=c.intrinsics,
                                             hfov_deg=c.hfov_deg, camera=c.camera)
        prediction = self.predictor.predict(rgb, intrinsics=self.intrinsics)
        if self._depth_predictor is None:
            return prediction
        depth = self._depth_predictor.predict(rgb, intrinsics=self.intrinsics)
        h, w = prediction.depth_m.shape
        return replace(prediction, depth_m=cv2.resize(depth.depth_m, (w, h), interpolation=cv2.INTER_LINEAR),
                       speed_ms={stage: ms + depth.speed_ms[stage] for stage, ms in prediction.speed_ms.items()})

    def interpret(self, prediction: Prediction, timestamp_s: float) -> Perceived:
        """People, floor, fused distances and tracks from a prediction of `predict`, in time order."""
        c = self.config
        start = time.perf_counter()
        people, instances = find_people(prediction.depth_m, prediction.person_mask, self.intrinsics,
                                        person_prob=prediction.person_prob, frame_hw=prediction.frame_hw,
                                        config=c.people)
        self._update_plane(prediction)
        floor_factor = self._floor_scale(prediction)
        fused = [self._fuse(person, prediction, floor_factor) for person in people]
        people = [person for person, _, _ in fused]
        tracked = time.perf_counter()
        if self.tracker is not None:
            people = self.tracker.update(people, timestamp_s, [sigma for _, sigma, _ in fused],
                                         [position for _, _, position in fused])
            people, instances = _renumbered(people, instances)
        people = [replace(p, too_close=self._too_close(p)) for p in people]
        done = time.perf_counter()
        self._frames += 1
        speed = {**prediction.speed_ms, "postprocess": prediction.speed_ms.get("postprocess", 0.0)
                 + 1000 * (tracked - start), "tracking": 1000 * (done - tracked)}
        return Perceived(prediction, instances, people, self.plane, speed)

    def _update_plane(self, prediction: Prediction) -> None:
        c = self.config
        if self.plane is not None and (self.plane.source == "given" or self._frames % c.refit_every):
            return
        fitted = fit_ground_plane(prediction.depth_m, self._model_intrinsics(prediction),
                                  exclude=prediction.person_mask, height_m=c.camera_height_m, seed=self._frames)
        if fitted is not None and self.plane is not None:  # a mounted camera: average the fits
            normal = np.add(self.plane.normal, fitted.normal)
            fitted = GroundPlane(tuple(float(v) for v in normal / np.linalg.norm(normal)),
                                 (self.plane.height_m + fitted.height_m) / 2, fitted.source)
        self.plane = fitted or self.plane

    def _floor_scale(self, prediction: Prediction) -> float | None:
        """This frame's `floor_scale` factor, where the floor plane is metric (the mounting height known)."""
        plane = self.plane
        if plane is None or plane.source == "fitted":
            return None
        hw = prediction.depth_m.shape
        if self._floor is None or self._floor[0] is not plane or self._floor[1].shape != hw:
            self._floor = plane, plane.depth_map(self._model_intrinsics(prediction), hw)
        return floor_scale(prediction.depth_m, prediction.person_mask, self._floor[1])

    def _model_intrinsics(self, prediction: Prediction):
        """The camera's intrinsics at the prediction's (model) resolution."""
        h, w = prediction.depth_m.shape
        return self.intrinsics.scaled(w / prediction.frame_hw[1], h / prediction.frame_hw[0])

    def _fuse(self, person: Person, prediction: Prediction, floor_factor: float | None
              ) -> tuple[Person, float, tuple[float, float, float]]:
        """The person with its distance from every source that applies, fused; the sigma (m) and the
        3D position (m) of the fusion the tracker matches on (`fuse_distances`' floor_scale_with_foot).
        floor_factor: the frame's floor_scale factor, or None."""
        network = person.distance_m
        sources = {"network": network}
        plane = self.plane
        if plane is not None and plane.source != "fitted":  # a metric floor: the mounting height is known
            below = depth_below_foot(prediction.depth_m, person.foot_px, prediction.frame_hw)
            foot = foot_distance(person.foot_px, person.bbox, plane, self.intrinsics, prediction.frame_hw, below)
            sources["ground_plane"] = foot
            x0, y0, x1, y1 = person.bbox
            whole = foot is not None and y0 > 1 and (y1 - y0) >= 1.6 * (x1 - x0)  # upright, head in view
            sources["height_prior"] = (height_prior_distance(person.foot_px, y0 - 0.5, plane, self.intrinsics)
                                       if whole else None)
            sources["floor_scale"] = None if floor_factor is None else floor_factor * network
        given = {name: sources[name] for name in self.config.fuse_sources if name in sources}
        cut = cut_by_bottom_edge(person.bbox, prediction.frame_hw[0])
        tracked, sigma, _ = fuse_distances(given, self.fusion, cut=cut)
        distance, _, used = fuse_distances(given, self.fusion, cut=cut, floor_scale_with_foot=False)
        x, y, z = person.centroid_m

        def on_ray(d: float) -> tuple[float, float, float]:  # the centroid's ray at distance d
            return x / z * d, y / z * d, d

        return (replace(person, distance_m=distance, distance_raw_m=distance,
                        nearest_m=person.nearest_m * distance / network, centroid_m=on_ray(distance),
                        distance_sources_m=sources, distance_sources=used), sigma, on_ray(tracked))

    def _too_close(self, person: Person) -> bool:
        c = self.config
        near = c.warn_distance_m is not None and person.nearest_m < c.warn_distance_m
        soon = (c.warn_ttc_s is not None and person.time_to_contact_s is not None
                and person.time_to_contact_s < c.warn_ttc_s)
        return bool(near or soon)


def fusion_calibration(predictor) -> FusionCalibration:
    """The fusion calibration the predictor's weights carry, else the default one."""
    stored = getattr(getattr(predictor, "info", None), "fusion", None)
    try:
        return DEFAULT_FUSION if stored is None else FusionCalibration.from_dict(stored)
    except ValueError as error:
        where = getattr(predictor, "model_path", None)
        raise ValueError(f"{where}: {error}" if where else str(error)) from None


def _trained_size_twin(predictor):
    """The predictor at its model's trained input size when it runs a larger one, else None.

    A larger input finds smaller people, but its depth is off: on the development clips (stage 8,
    240x320 for 120x160, benchmarks/tracking_fusion.py) the network's person distances 14.3 % against
    8.2 %, the fitted floor's pitch 17.5 degrees against 0.8. So the depth then comes from a second
    pass at the trained size.
    """
    trained = predictor.at_trained_size() if hasattr(predictor, "at_trained_size") else predictor
    ours, theirs = getattr(predictor, "input_hw", None), getattr(trained, "input_hw", None)
    return trained if ours and theirs and ours[0] * ours[1] > theirs[0] * theirs[1] else None


def _renumbered(people: list[Person], instances: np.ndarray) -> tuple[list[Person], np.ndarray]:
    """The people reported (a subset of the frame's, nearest first) as ids 1..N, and the instance map
    with those ids (0 where a person was not reported)."""
    remap = np.zeros(int(instances.max()) + 1, np.int32)
    for new_id, person in enumerate(people, start=1):
        remap[person.id] = new_id
    return [replace(p, id=i) for i, p in enumerate(people, start=1)], remap[instances]
