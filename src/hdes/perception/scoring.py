"""`hdes run` output scored against exact ground truth (synthetic clips know every person's
identity and distance in every frame): detection, identity, distance per source, velocity."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..data.format import FrameRecord
from .geometry import cut_by_bottom_edge
from .boxes import box_iou

#: the distance estimates scored, as named in a person's `distance_sources_m`, then the fused ones
DISTANCES = ("network", "ground_plane", "height_prior", "floor_scale", "fused", "fused_smoothed")
#: bounds (m) of the true-distance bins that the network's and the reported errors are split by
DISTANCE_BINS_M = (1.5, 2.5, 3.5, 5.0)
_BIN_LABELS = [f"{start:g}-{end:g} m" for start, end in zip((0.0, *DISTANCE_BINS_M), DISTANCE_BINS_M)] + [
    f">= {DISTANCE_BINS_M[-1]:g} m"]


@dataclass
class PeopleScore:
    """Counts over person-frames and signed errors; `summary()` gives the medians."""

    person_frames: int = 0  # ground-truth people over all frames
    matched: int = 0
    missed: int = 0  # ground-truth people with no predicted person (box IoU below min_iou)
    false: int = 0  # predicted people with no ground-truth person
    id_switches: int = 0  # a ground-truth person matched to another track id than before
    relative_errors: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))  # (est - gt) / gt
    # the reported (fused, smoothed) distance's errors by the sources fused into it, e.g. "network+ground_plane"
    by_sources: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    # the same by whether the predicted box reaches the image's bottom edge ("feet out of view": no floor)
    by_bottom_edge: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    # each source's errors over the person-frames whose box reaches the bottom edge (FusionCalibration.rel_bias_cut)
    cut_relative_errors: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    # (network error, reported error) of each matched person-frame, by the bin of its true distance
    by_true_distance: dict[str, list[tuple[float, float]]] = field(default_factory=lambda: defaultdict(list))
    velocity_errors_mps: list[float] = field(default_factory=list)  # predicted - true, every tracked person
    approach_velocity_errors_mps: list[float] = field(default_factory=list)  # people approaching > 0.3 m/s
    ttc_relative_errors: list[float] = field(default_factory=list)  # approaching; none predicted counts 1.0
    fitted_pitch_errors_deg: list[float] = field(default_factory=list)  # fitted floor's pitch - true, each frame

    def add(self, other: PeopleScore) -> None:
        for name in ("person_frames", "matched", "missed", "false", "id_switches"):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        for mine, theirs in ((self.relative_errors, other.relative_errors), (self.by_sources, other.by_sources),
                             (self.by_bottom_edge, other.by_bottom_edge), (self.by_true_distance, other.by_true_distance),
                             (self.cut_relative_errors, other.cut_relative_errors)):
            for name, values in theirs.items():
                mine[name].extend(values)
        self.velocity_errors_mps += other.velocity_errors_mps
        self.approach_velocity_errors_mps += other.approach_velocity_errors_mps
        self.ttc_relative_errors += other.ttc_relative_errors
        self.fitted_pitch_errors_deg += other.fitted_pitch_errors_deg

    @property
    def median_rel(self) -> float | None:
        """Median |relative error| of the reported (fused, smoothed) distance."""
        return _median_abs(self.relative_errors["fused_smoothed"])

    def summary(self) -> dict:
        per_100 = 100 / max(self.person_frames, 1)
        return {
            "person_frames": self.person_frames,
            "id_switches_per_100": round(self.id_switches * per_100, 2),
            "missed_per_100": round(self.missed * per_100, 1), "false_per_100": round(self.false * per_100, 1),
            "median_abs_rel": {name: _median_abs(self.relative_errors[name]) for name in DISTANCES},
            "median_rel_bias": {name: _median(self.relative_errors[name]) for name in DISTANCES},
            "median_rel_bias_cut": {name: _median(self.cut_relative_errors[name]) for name in DISTANCES},
            "estimates_cut": {name: len(self.cut_relative_errors[name]) for name in DISTANCES},
            "rel_sigma": {name: _robust_sigma(self.relative_errors[name]) for name in DISTANCES},
            "estimates": {name: len(self.relative_errors[name]) for name in DISTANCES},
            "fused_smoothed_by_sources": {name: {"median_abs_rel": _median_abs(values), "person_frames": len(values)}
                                          for name, values in sorted(self.by_sources.items())},
            "fused_smoothed_by_bottom_edge": {name: {"median_abs_rel": _median_abs(values), "median_rel_bias": _median(values),
                                                     "person_frames": len(values)}
                                              for name, values in sorted(self.by_bottom_edge.items())},
            "by_true_distance": {label: {"person_frames": len(pairs), "network_median_abs_rel": _median_abs([n for n, _ in pairs]),
                                         "fused_smoothed_median_abs_rel": _median_abs([r for _, r in pairs])}
                                 for label in _BIN_LABELS if (pairs := self.by_true_distance.get(label))},
            "radial_velocity_median_abs_mps": _median_abs(self.velocity_errors_mps),
            "approach_velocity_median_abs_mps": _median_abs(self.approach_velocity_errors_mps),
            "ttc_median_abs_rel": _median_abs(self.ttc_relative_errors), "ttc_frames": len(self.ttc_relative_errors),
            "fitted_pitch_median_abs_deg": _median_abs(self.fitted_pitch_errors_deg),
        }


def _distance_bin(distance_m: float) -> str:
    """The label of the bin of DISTANCE_BINS_M that a true distance (m) falls in, e.g. "1.5-2.5 m"."""
    return _BIN_LABELS[int(np.searchsorted(DISTANCE_BINS_M, distance_m, side="right"))]


def _median(values) -> float | None:
    return round(float(np.median(values)), 4) if len(values) else None


def _median_abs(values) -> float | None:
    return _median(np.abs(values)) if len(values) else None


def _robust_sigma(values) -> float | None:
    """1.4826 * median absolute deviation: the standard deviation of the bulk, outliers aside."""
    return round(1.4826 * float(np.median(np.abs(np.asarray(values) - np.median(values)))), 4) if len(values) else None


def score_people(records: list[dict], truth: list[FrameRecord], frame_dt_s: float, min_iou: float = 0.3
                 ) -> PeopleScore:
    """records: `hdes run`'s JSON-lines dicts of one clip, in order; truth: the clip's FrameRecords
    (same frames, one sequence). Predicted and true people are matched as CLEAR MOT does (Bernardin
    and Stiefelhagen, 2008): a true person keeps the track it was matched to last while their boxes
    still overlap by min_iou, and the rest are matched by box IoU (Hungarian). So a person hidden
    behind another, whose merged blob continues the other's track, is missed, not switched."""
    score = PeopleScore()
    true_distance: dict[int, dict[int, float]] = defaultdict(dict)  # person id -> frame -> distance
    for step, frame in enumerate(truth):
        for person in frame.people or ():
            true_distance[person.id][step] = person.distance_m
    last_track: dict[int, int] = {}
    for record in records:
        step = record["frame"]
        predicted, gt = record["people"], list(truth[step].people or ())
        plane, true_pitch = record.get("ground_plane"), truth[step].extra.get("camera_pitch_deg")
        if plane is not None and plane["source"] != "given" and true_pitch is not None:
            score.fitted_pitch_errors_deg.append(plane["pitch_deg"] - true_pitch)
        matches = []
        if predicted and gt:
            iou = box_iou(np.array([p["bbox"] for p in predicted], float), np.array([t.bbox for t in gt], float))
            track_ids = [p["track_id"] for p in predicted]
            for j, true in enumerate(gt):
                kept = last_track.get(true.id)
                i = track_ids.index(kept) if kept in track_ids else None
                if i is not None and iou[i, j] >= min_iou and i not in {i for i, _ in matches}:
                    matches.append((i, j))
            free_p = [i for i in range(len(predicted)) if i not in {i for i, _ in matches}]
            free_t = [j for j in range(len(gt)) if j not in {j for _, j in matches}]
            rest = iou[np.ix_(free_p, free_t)]
            matches += [(free_p[a], free_t[b]) for a, b in zip(*linear_sum_assignment(-rest)) if rest[a, b] >= min_iou]
        score.person_frames += len(gt)
        score.matched += len(matches)
        score.missed += len(gt) - len(matches)
        score.false += len(predicted) - len(matches)
        for i, j in matches:
            person, true = predicted[i], gt[j]
            if person["track_id"] is not None:
                if true.id in last_track and last_track[true.id] != person["track_id"]:
                    score.id_switches += 1
                last_track[true.id] = person["track_id"]
            estimates = {**person["distance_sources_m"], "fused": person["distance_raw_m"],
                         "fused_smoothed": person["distance_m"]}
            errors = {name: (value - true.distance_m) / true.distance_m
                      for name, value in estimates.items() if value is not None}
            for name, error in errors.items():
                score.relative_errors[name].append(error)
            reported_error = errors["fused_smoothed"]
            score.by_sources["+".join(person["distance_sources"])].append(reported_error)
            cut = cut_by_bottom_edge(person["bbox"], truth[step].height)
            score.by_bottom_edge["feet out of view" if cut else "feet in view"].append(reported_error)
            if cut:
                for name, error in errors.items():
                    score.cut_relative_errors[name].append(error)
            score.by_true_distance[_distance_bin(true.distance_m)].append((errors["network"], reported_error))
            series = true_distance[true.id]
            if person["radial_velocity_mps"] is None or step - 1 not in series or step + 1 not in series:
                continue
            velocity = (series[step + 1] - series[step - 1]) / (2 * frame_dt_s)
            score.velocity_errors_mps.append(person["radial_velocity_mps"] - velocity)
            if velocity < -0.3:
                score.approach_velocity_errors_mps.append(person["radial_velocity_mps"] - velocity)
                ttc, predicted_ttc = true.distance_m / -velocity, person["time_to_contact_s"]
                score.ttc_relative_errors.append(1.0 if predicted_ttc is None else (predicted_ttc - ttc) / ttc)
    return score
