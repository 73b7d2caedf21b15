"""People over time: a constant-velocity Kalman filter on each person's 3D position and
Hungarian assignment (`scipy.optimize.linear_sum_assignment`) on box IoU and 3D distance,
in the manner of SORT / ByteTrack, on numpy alone."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linear_sum_assignment

from .boxes import box_iou
from .people import Person


@dataclass(frozen=True)
class TrackerConfig:
    """How detections become tracks. Defaults measured on synthetic clips with the shipped weights
    (benchmarks/tracking_fusion.py; docs/BENCHMARKS.md "Tracking and fused distances")."""

    max_missed_frames: int = 10  # a confirmed track not seen for more frames is dropped
    # a track is reported from its min_hits-th matched frame on (in a stream's first min_hits frames at
    # once), and a track not yet confirmed is dropped at its first miss (SORT's min_hits): fragments and
    # flickering false people of a weak mask rarely last 3 frames in a row, people do (0.2 s at 10
    # frames/s before a new person is reported)
    min_hits: int = 3
    # only detections scoring at least this (mean person probability) start a track; weaker ones may
    # continue one (ByteTrack's second association): 0.75 keeps 93 % of the true people and 23 % of
    # the false ones as track starters with the shipped weights
    new_track_score: float = 0.75
    gate_m: float = 1.0  # a detection farther than this from a track's prediction (plus max_speed_mps
    max_speed_mps: float = 2.5  # times the time since it was last seen) cannot continue it ...
    min_iou: float = 0.3  # ... unless their boxes overlap at least this much
    # process noise: typical acceleration of a walking person; 1.0 on the development clips (sitting 8,
    # stage 8): fused + smoothed 4.5 % against 4.8 % at 0.5, the approach speed as good (0.21 m/s), 5.3 % at 0.3
    accel_mps2: float = 1.0
    velocity_after_frames: int = 5  # a track reports velocity and time to contact from this age on
    # each track learns its person's ratio of the geometry-fused distance to the network's (a running
    # mean with this weight on the newest frame) and applies it to frames the network alone measures
    # (no floor in view, feet cut by the border or hidden): "track_scale" among the sources; 0 turns it off
    scale_gain: float = 0.3
    lateral_sigma_m: float = 0.05  # measurement noise across the line of sight, beside the fused depth's
    approach_mps: float = 0.1  # below this approach speed there is no time to contact


class _Track:
    """State (x, y, z, vx, vy, vz) in metres and m/s with its (6, 6) covariance."""

    def __init__(self, track_id: int, position: np.ndarray, noise: np.ndarray, box, timestamp_s: float):
        self.id = track_id
        self.state = np.concatenate([position, np.zeros(3)])
        self.cov = np.diag(np.concatenate([noise, np.full(3, 1.0)]))  # speed unknown: ~1 m/s
        self.box = np.asarray(box, np.float64)
        self.seen_s = timestamp_s
        self.age = 1
        self.missed = 0
        self.scale: float | None = None  # fused / network distance of this person, learnt where geometry applied
        self.report_ratio: float | None = None  # reported / matched distance (`PersonTracker.update`'s positions_m)

    def predict(self, f: np.ndarray, q: np.ndarray) -> None:
        """One step of the motion model: (6, 6) transition f and process noise q (`_motion`)."""
        self.state = f @ self.state
        self.cov = f @ self.cov @ f.T + q

    def correct(self, position: np.ndarray, noise: np.ndarray) -> None:
        h = np.eye(3, 6)
        s = h @ self.cov @ h.T + np.diag(noise)
        gain = self.cov @ h.T @ np.linalg.inv(s)
        self.state = self.state + gain @ (position - h @ self.state)
        self.cov = (np.eye(6) - gain @ h) @ self.cov


def _geometry_measured(person: Person) -> bool:
    """The person's distance came from geometry (the floor, the feet or the height), not the network alone."""
    return bool(set(person.distance_sources) - {"network", "track_scale"})


def _motion(dt: float, accel: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant velocity over dt seconds: the (6, 6) transition of (position, velocity) and its process
    noise, white-noise acceleration accel (m/s^2) on each axis alike: [[dt^4/4, dt^3/2], [dt^3/2, dt^2]] a^2."""
    f = np.eye(6)
    f[:3, 3:] = dt * np.eye(3)
    q = np.kron(np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * accel**2, np.eye(3))
    return f, q


class PersonTracker:
    """Gives each person a track id that persists over frames, and a smoothed distance, radial
    velocity and time to contact.

        tracker = PersonTracker()
        people = tracker.update(people, timestamp_s, sigmas_m)   # once per frame, in time order

    Each frame, the tracks' predicted positions are matched first to the detections that may start a
    track (score >= new_track_score), then the tracks left over to the weaker detections; detections of
    tracks not yet confirmed (min_hits) are not reported.
    """

    def __init__(self, config: TrackerConfig = TrackerConfig()):
        self.config = config
        self.tracks: list[_Track] = []
        self._next_id = 1
        self._last_s: float | None = None
        self._frames = 0

    def update(self, people: list[Person], timestamp_s: float, sigmas_m: list[float] | None = None,
               positions_m: list[tuple[float, float, float]] | None = None) -> list[Person]:
        """people: this frame's detections (centroid_m at the fused distance); sigmas_m: each one's
        distance standard deviation (m); positions_m: each one's (x, y, z) in metres to match and filter
        on, where it differs from centroid_m (`hdes run` matches on a steadier fusion than it reports):
        the track then reports its filtered depth and velocity times a running mean of the reported
        distance over the matched depth. Returns the people of confirmed tracks, with the track fields
        filled, in the order given."""
        c = self.config
        people = list(people)  # matched people may come back rescaled (`_scaled`)
        dt = 0.0 if self._last_s is None else max(0.0, timestamp_s - self._last_s)
        self._last_s = timestamp_s
        self._frames += 1
        if self.tracks:
            motion = _motion(dt, c.accel_mps2)
            for track in self.tracks:
                track.predict(*motion)
        sigmas = sigmas_m if sigmas_m is not None else [0.1 * p.distance_m for p in people]
        positions = np.array([p.centroid_m for p in people] if positions_m is None else positions_m,
                             np.float64).reshape(-1, 3)
        ratios = [None if positions_m is None else p.distance_raw_m / max(pos[2], 1e-6)
                  for p, pos in zip(people, positions)]
        noises = [self._noise(pos, sigma) for pos, sigma in zip(positions, sigmas)]
        strong = [d for d, p in enumerate(people) if p.score >= c.new_track_score]
        weak = [d for d, p in enumerate(people) if p.score < c.new_track_score]
        matches = self._assign(list(range(len(self.tracks))), strong, people, positions, timestamp_s)
        left = [t for t in range(len(self.tracks)) if t not in {t for t, _ in matches}]
        matches += self._assign(left, weak, people, positions, timestamp_s)
        track_of: dict[int, _Track] = {}
        for t, d in matches:
            track = self.tracks[t]
            people[d], positions[d] = self._scaled(people[d], positions[d], track)
            track.correct(positions[d], noises[d])
            track.box, track.seen_s, track.missed = np.asarray(people[d].bbox, np.float64), timestamp_s, 0
            track.age += 1
            track_of[d] = track
        matched = {t for t, _ in matches}
        for t, track in enumerate(self.tracks):
            if t not in matched:
                track.missed += 1
        self.tracks = [t for t in self.tracks
                       if t.missed <= (c.max_missed_frames if t.age >= c.min_hits else 0)]
        for d in strong:
            if d not in track_of:
                track = _Track(self._next_id, positions[d], noises[d], people[d].bbox, timestamp_s)
                self._next_id += 1
                self.tracks.append(track)
                track_of[d] = track
        starting = self._frames <= c.min_hits
        return [self._report(person, track_of[d], ratios[d]) for d, person in enumerate(people)
                if d in track_of and (track_of[d].age >= c.min_hits or starting)]

    def _scaled(self, person: Person, position: np.ndarray, track: _Track) -> tuple[Person, np.ndarray]:
        """Learns the track's distance ratio from a person measured with geometry, or applies it to a
        person the network alone measured (its distance and centroid rescaled, times the track's
        report_ratio, and its matched position)."""
        gain, network = self.config.scale_gain, person.distance_sources_m.get("network")
        if not gain or not network:
            return person, position
        if _geometry_measured(person):
            ratio = position[2] / network
            track.scale = ratio if track.scale is None else (1 - gain) * track.scale + gain * ratio
            return person, position
        if track.scale is None:
            return person, position
        matched = track.scale * network / position[2]
        factor = track.scale * (track.report_ratio or 1.0) * network / person.distance_raw_m
        return replace(person, distance_m=person.distance_m * factor, distance_raw_m=person.distance_raw_m * factor,
                       nearest_m=person.nearest_m * factor, centroid_m=tuple(v * factor for v in person.centroid_m),
                       distance_sources_m={**person.distance_sources_m, "track_scale": track.scale * network},
                       distance_sources=(*person.distance_sources, "track_scale")), position * matched

    def _noise(self, position: np.ndarray, sigma_m: float) -> np.ndarray:
        """Variances (m^2) of a measured position: the depth error scales x and y with z."""
        z = max(position[2], 1e-3)
        lateral = self.config.lateral_sigma_m
        return np.array([(lateral + abs(position[0] / z) * sigma_m) ** 2,
                         (lateral + abs(position[1] / z) * sigma_m) ** 2, sigma_m**2])

    def _assign(self, tracks: list[int], detections: list[int], people: list[Person], positions: np.ndarray,
                timestamp_s: float) -> list[tuple[int, int]]:
        """Hungarian matching of self.tracks[tracks] to people[detections] on box IoU and 3D distance
        from each track's prediction, gated; returns (track index, detection index) pairs."""
        if not tracks or not detections:
            return []
        c = self.config
        chosen = [self.tracks[t] for t in tracks]
        predicted = np.array([t.state[:3] for t in chosen])
        distance = np.linalg.norm(predicted[:, None] - positions[detections][None], axis=-1)
        iou = box_iou(np.array([t.box for t in chosen]), np.array([people[d].bbox for d in detections], np.float64))
        gate = c.gate_m + c.max_speed_mps * np.array([timestamp_s - t.seen_s for t in chosen])[:, None]
        allowed = (distance < gate) | (iou >= c.min_iou)
        cost = np.where(allowed, (1 - iou) + np.minimum(distance / gate, 2.0), 1e6)
        rows, cols = linear_sum_assignment(cost)
        return [(tracks[r], detections[k]) for r, k in zip(rows, cols) if allowed[r, k]]

    def _report(self, person: Person, track: _Track, ratio: float | None) -> Person:
        """The person with its track's smoothed distance (the filtered depth), velocity and age. ratio:
        this frame's reported / matched distance (None: they are one), learnt where geometry measured it."""
        if ratio is not None and _geometry_measured(person):
            gain, last = self.config.scale_gain, track.report_ratio
            track.report_ratio = ratio if last is None or not gain else (1 - gain) * last + gain * ratio
        z, vz = (float(v) * (track.report_ratio or 1.0) for v in track.state[[2, 5]])
        tracked = track.age > 1
        settled = track.age >= self.config.velocity_after_frames
        velocity = vz if settled else None
        ttc = z / -vz if settled and vz < -self.config.approach_mps else None
        return replace(person, track_id=track.id, distance_m=z if tracked else person.distance_m,
                       radial_velocity_mps=velocity, time_to_contact_s=ttc, track_age_frames=track.age)
