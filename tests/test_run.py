"""`hdes run` and `hdes demo`: people from depth + masks, the pipeline, outputs and failures."""

import json
import subprocess
import sys
import threading
from dataclasses import replace

import cv2
import numpy as np
import pytest

from hdes.cli import main
from hdes.data.synth.generator import FrameRenderer, SynthConfig
from hdes.deploy.predictor import SHIPPED_WEIGHTS, Predictor
from hdes.perception.demo import approach_warnings, demo
from hdes.perception.people import Person, find_people, intrinsics_for
from hdes.perception.pipeline import RunConfig, run

OPTIONAL_FLOAT = (float, int, type(None))
PERSON_KEYS = {"id": int, "track_id": (int, type(None)), "distance_m": (float, int),
               "distance_raw_m": (float, int), "distance_sources_m": dict, "distance_sources": list,
               "nearest_m": (float, int), "centroid_m": list, "bearing_deg": (float, int),
               "radial_velocity_mps": OPTIONAL_FLOAT, "time_to_contact_s": OPTIONAL_FLOAT,
               "track_age_frames": int, "bbox": list, "pixels": int, "too_close": bool}
FRAME_KEYS = {"frame": int, "source": str, "timestamp_s": (float, int), "latency_ms": (float, int), "width": int,
              "height": int, "ground_plane": (dict, type(None)), "people": list}


def check_schema(line: str) -> dict:
    record = json.loads(line)
    assert set(record) == set(FRAME_KEYS)
    for key, kind in FRAME_KEYS.items():
        assert isinstance(record[key], kind), key
    for person in record["people"]:
        assert set(person) == set(PERSON_KEYS)
        for key, kind in PERSON_KEYS.items():
            assert isinstance(person[key], kind), key
        assert len(person["centroid_m"]) == 3 and len(person["bbox"]) == 4
        assert {"network", "floor_scale"} & set(person["distance_sources"])  # the anchor of the fusion
        assert set(person["distance_sources"]) <= set(person["distance_sources_m"])
    return record


@pytest.fixture(scope="module")
def synthetic_frames():
    """Two frames of the approach scenario with exact depth: rgb, depth, instances, record each."""
    renderer = FrameRenderer(SynthConfig(preset="cad60", frames=10, seed=5, sequence_length=10,
                                         scenario="approach", clean_depth=True))
    return [renderer.frame(i) for i in (0, 6)]


def test_people_split_where_depth_jumps_and_nearest_first():
    depth = np.full((60, 80), 5.0, np.float32)
    mask = np.zeros((60, 80), bool)
    mask[10:50, 10:30] = True  # one blob ...
    depth[10:50, 10:20] = 3.0
    depth[10:50, 20:30] = 2.0  # ... two people: a 1 m jump between them
    people, instances = find_people(depth, mask, intrinsics_for(80, 60), warn_distance_m=2.5)
    assert [round(p.distance_m, 2) for p in people] == [2.0, 3.0]
    assert [p.too_close for p in people] == [True, False]
    assert set(np.unique(instances)) == {0, 1, 2}
    assert (instances[mask] > 0).all()  # cut pixels are given back to a person
    k = intrinsics_for(80, 60, hfov_deg=90.0)
    assert k.fx == pytest.approx(40.0)
    assert intrinsics_for(640, 480, camera="cad120").fx == pytest.approx(525.0)
    assert intrinsics_for(256, 212, camera="epfl").fx == pytest.approx(182.5)
    assert people[0].bearing_deg < 0  # left of the optical axis
    # measured at half the resolution, reported in the frame's pixels
    half, _ = find_people(depth[::2, ::2], mask[::2, ::2], intrinsics_for(80, 60), frame_hw=(60, 80))
    assert [p.bbox for p in half] == [p.bbox for p in people]
    assert [p.pixels for p in half] == [p.pixels for p in people]


def test_a_person_broken_at_the_waist_stays_one_person():
    depth = np.full((60, 80), 6.0, np.float32)
    mask = np.zeros((60, 80), bool)
    mask[10:28, 30:40] = True  # torso
    mask[31:50, 31:39] = True  # legs, 3 rows below
    depth[mask] = 3.0
    people, _ = find_people(depth, mask, intrinsics_for(80, 60))
    assert len(people) == 1 and people[0].bbox == (30, 10, 40, 50)


@pytest.mark.parametrize("weights", list(SHIPPED_WEIGHTS))
def test_speed_path_matches_the_full_resolution_path(synthetic_frames, weights):
    predictor = Predictor(weights)
    for rgb, depth, instances, record in synthetic_frames:
        k = record.intrinsics
        prediction = predictor.predict(rgb)
        assert prediction.depth_m.shape != rgb.shape[:2] and prediction.frame_hw == rgb.shape[:2]
        # the post-processing: people at the network's output size, reported in the frame's pixels,
        # match those of the frame itself on the same (exact) depth and masks
        step = rgb.shape[0] // prediction.depth_m.shape[0]
        small, _ = find_people(depth[::step, ::step], instances[::step, ::step] > 0, k, frame_hw=rgb.shape[:2])
        whole, _ = find_people(depth, instances > 0, k)
        assert len(small) == len(whole)
        for a, b in zip(small, whole):
            assert _iou(a.bbox, b.bbox) >= 0.8 and a.distance_m == pytest.approx(b.distance_m, rel=0.01)
        # the network's outputs: each person of the full-resolution path is found by the speed path. How
        # near the truth each path's distances are is a property of the weights, measured on 360 frames
        # by scripts/speed_path_check.py in the release checks (until sitting 18 it was asserted here on
        # the 3 people of these two frames, where one person's error decided it)
        fast, _ = find_people(prediction.depth_m, prediction.person_mask, k, frame_hw=prediction.frame_hw)
        full = predictor.predict(rgb, full_resolution=True)
        assert full.depth_m.shape == rgb.shape[:2]
        slow, _ = find_people(full.depth_m, full.person_mask, k)
        for person in [p for p in slow if p.pixels >= 400]:
            assert max(_iou(f.bbox, person.bbox) for f in fast) >= 0.5


def test_ground_plane_distance_is_exact_on_clean_depth(synthetic_frames):
    from hdes.perception.geometry import GroundPlane, fit_ground_plane

    for rgb, depth, instances, record in synthetic_frames:
        k, height = record.intrinsics, record.extra["camera_height_m"]
        plane = fit_ground_plane(depth, k, exclude=instances > 0)
        assert plane.height_m == pytest.approx(height, abs=0.01)
        known = fit_ground_plane(depth, k, exclude=instances > 0, height_m=height)
        floor = (instances == 0) & (depth > 0)
        floor[: int(0.8 * depth.shape[0])] = False  # the lowest rows: floor in every approach frame
        v, u = np.nonzero(floor)
        for plane_ in (plane, known):
            predicted = np.array([plane_.depth_at(x, y, k) for x, y in zip(u[::97], v[::97])])
            assert np.abs(predicted / depth[v[::97], u[::97]] - 1).max() < 0.005
            floor_map = plane_.depth_map(k, depth.shape)  # every pixel at once, 0 above the horizon
            np.testing.assert_allclose(floor_map[v[::97], u[::97]], predicted, rtol=1e-5)
    level = GroundPlane.from_mounting(1.0, 0.0)
    assert level.depth_at(k.cx, k.cy + k.fy / 4, k) == pytest.approx(4.0)  # 1 m down at 1/4 slope
    level_map = level.depth_map(k, (record.height, record.width))
    assert np.all(level_map[: int(k.cy) + 1] == 0) and level_map[-1].min() > 0  # nothing at or above the horizon
    with pytest.raises(ValueError, match="camera-height"):
        GroundPlane.from_mounting(-1.0, 10.0)


class _ExactPredictor:
    """A predictor that returns the frame's true depth and person mask (for the geometry alone)."""

    def __init__(self, depth, instances):
        self.depth, self.instances = depth, instances

    def predict(self, rgb, intrinsics=None):
        from hdes.deploy.processing import Prediction

        mask = self.instances > 0
        return Prediction(self.depth, mask.astype(np.float32), mask, rgb.shape[:2])


@pytest.mark.parametrize("fuse, height_prior_fused", [(None, False), (("network", "ground_plane", "height_prior"), True)])
def test_the_height_prior_is_measured_always_and_fused_only_when_asked(synthetic_frames, fuse, height_prior_fused):
    from hdes.perception.perceive import Perception, PerceptionConfig

    rgb, depth, instances, record = synthetic_frames[0]
    options = {} if fuse is None else {"fuse_sources": fuse}
    config = PerceptionConfig(intrinsics=record.intrinsics.as_tuple(), camera_height_m=record.extra["camera_height_m"],
                              camera_pitch_deg=record.extra["camera_pitch_deg"], **options)
    people = Perception(_ExactPredictor(depth, instances), config)(rgb, 0.0).people
    assert people and all(p.distance_sources_m["height_prior"] is not None for p in people)
    assert any("ground_plane" in p.distance_sources for p in people)
    assert any("height_prior" in p.distance_sources for p in people) == height_prior_fused


def test_floor_scale_undoes_a_depth_scale_error_where_the_floor_is_seen(synthetic_frames):
    from hdes.perception.geometry import FusionCalibration
    from hdes.perception.perceive import Perception, PerceptionConfig

    rgb, depth, instances, record = synthetic_frames[0]
    config = PerceptionConfig(intrinsics=record.intrinsics.as_tuple(), camera_height_m=record.extra["camera_height_m"],
                              camera_pitch_deg=record.extra["camera_pitch_deg"])
    exact = Perception(_ExactPredictor(depth, instances), config)(rgb, 0.0).people
    calibrated = {"network": 0.1, "ground_plane": 0.05, "height_prior": 0.2, "floor_scale": 0.05}
    # the default calibration predates floor_scale: measured, not fused; with a foot point in view the
    # reported distance fuses the network and the foot, so the floor alone is asked for here
    for calibration, fused in ((None, False), (FusionCalibration(calibrated), True)):
        far = Perception(_ExactPredictor(depth * 1.1, instances),  # a network that reads 10 % too far
                         replace(config, fuse_sources=("network", "floor_scale")))
        far.fusion = calibration or far.fusion
        for person, truth in zip(far(rgb, 0.0).people, exact):
            network = person.distance_sources_m["network"]
            assert network == pytest.approx(1.1 * truth.distance_sources_m["network"], rel=1e-4)
            assert person.distance_sources_m["floor_scale"] == pytest.approx(network / 1.1, rel=0.002)
            assert ("floor_scale" in person.distance_sources, "network" in person.distance_sources) == (fused, not fused)
            assert person.distance_raw_m == pytest.approx(network / 1.1 if fused else network, rel=0.002)


def _person(x_m: float, z_m: float, box) -> Person:
    return Person(id=1, distance_m=z_m, nearest_m=z_m, centroid_m=(x_m, 0.0, z_m), bearing_deg=0.0, bbox=box,
                  pixels=100, too_close=False, distance_raw_m=z_m)


def test_tracker_keeps_ids_through_a_crossing_and_a_three_frame_miss():
    from hdes.perception.tracking import PersonTracker

    tracker = PersonTracker()
    ids = {"walker": set(), "crosser": set()}
    for step in range(20):
        t = 0.1 * step
        walker_z = 6.0 - 1.5 * t  # walks towards the camera at 1.5 m/s
        crosser_x = -1.5 + 1.5 * t  # crosses in front of the walker (same boxes around step 10), 3 m away
        people = [_person(0.0, walker_z, (150, 60, 170, 180)),
                  _person(crosser_x, 3.0, (int(160 + 50 * crosser_x) - 15, 50, int(160 + 50 * crosser_x) + 15, 200))]
        if 5 <= step < 8:
            people = people[1:]  # the walker is hidden for 3 frames
        tracked = tracker.update(people, t, [0.05 * p.distance_m for p in people])
        for person in tracked:
            ids["walker" if person.centroid_m[2] != 3.0 else "crosser"].add(person.track_id)
        if step == 19:
            walker = next(p for p in tracked if p.centroid_m[2] != 3.0)
            assert walker.radial_velocity_mps == pytest.approx(-1.5, abs=0.2)
            assert walker.time_to_contact_s == pytest.approx(walker.distance_m / 1.5, rel=0.2)
            assert walker.track_age_frames == 17
    assert len(ids["walker"]) == 1 and len(ids["crosser"]) == 1 and ids["walker"] != ids["crosser"]


def test_the_scorer_keeps_a_persons_track_while_it_still_overlaps_as_clear_mot_does():
    from hdes.data.format import FrameRecord, Intrinsics, PersonRecord
    from hdes.perception.scoring import score_people

    a, b, both = (0, 0, 10, 20), (8, 0, 20, 20), (0, 0, 20, 20)  # the merged blob overlaps b more (0.6 > 0.5)

    def seen(*people):
        return [{"bbox": list(box), "track_id": track, "distance_sources_m": {"network": 3.0}, "distance_raw_m": 3.0,
                 "distance_m": 3.0, "distance_sources": ["network"], "radial_velocity_mps": None,
                 "time_to_contact_s": None} for box, track in people]

    records = [{"frame": i, "people": people} for i, people in
               enumerate([seen((a, 1), (b, 2)), seen((both, 1)), seen((a, 1), (b, 2))])]
    truth = [FrameRecord(str(i), "s", 20, 20, Intrinsics(20.0, 20.0, 9.5, 9.5),
                         (PersonRecord(1, 3.0, (0.0, 0.0, 3.0), 200, a), PersonRecord(2, 3.0, (0.0, 0.0, 3.0), 240, b)))
             for i in range(3)]
    score = score_people(records, truth, 0.1)
    assert (score.id_switches, score.matched, score.missed, score.false) == (0, 5, 1, 0)


def test_fusion_weights_by_inverse_variance_and_drops_a_source_far_off():
    from hdes.perception.geometry import FusionCalibration, fuse_distances

    calibration = FusionCalibration({"network": 0.1, "ground_plane": 0.05})
    distance, _, used = fuse_distances({"network": 4.0, "ground_plane": 3.6}, calibration)
    expected = (4.0 / 0.4**2 + 3.6 / 0.18**2) / (1 / 0.4**2 + 1 / 0.18**2)
    assert distance == pytest.approx(expected) and used == ("network", "ground_plane")
    distance, _, used = fuse_distances({"network": 4.0, "ground_plane": 8.0, "height_prior": None}, calibration)
    assert distance == 4.0 and used == ("network",)


def test_the_floor_scaled_distance_stands_in_for_the_networks_and_anchors_the_fusion():
    from hdes.perception.geometry import FusionCalibration, fuse_distances

    calibration = FusionCalibration({"network": 0.1, "ground_plane": 0.05, "floor_scale": 0.05})
    distance, _, used = fuse_distances({"network": 4.4, "floor_scale": 4.0, "ground_plane": 4.1}, calibration)
    expected = (4.0 / 0.2**2 + 4.1 / 0.205**2) / (1 / 0.2**2 + 1 / 0.205**2)  # the network's 4.4 m left out
    assert distance == pytest.approx(expected) and used == ("floor_scale", "ground_plane")
    distance, _, used = fuse_distances({"network": 4.4, "floor_scale": 3.0, "ground_plane": 4.4}, calibration)
    assert distance == 3.0 and used == ("floor_scale",)  # the feet 3 sigma off the anchor are left out
    distance, _, used = fuse_distances({"network": 4.4, "floor_scale": 4.0}, FusionCalibration({"network": 0.1}))
    assert distance == 4.4 and used == ("network",)  # no spread measured for floor_scale: not fused


@pytest.mark.parametrize("ground_plane, used", [
    (4.1, ("network", "ground_plane")),  # an accepted foot point: the floor is not counted twice
    (7.0, ("floor_scale",)),  # a foot point 3 sigma off the network: the floor scale stands in
    (None, ("floor_scale",)),  # no foot point
])
def test_the_reported_fusion_uses_the_floor_scale_only_without_an_accepted_foot_point(ground_plane, used):
    from hdes.perception.geometry import FusionCalibration, fuse_distances

    calibration = FusionCalibration({"network": 0.1, "ground_plane": 0.05, "floor_scale": 0.05})
    estimates = {"network": 4.4, "floor_scale": 4.0, "ground_plane": ground_plane}
    assert fuse_distances(estimates, calibration, floor_scale_with_foot=False)[2] == used
    assert "network" not in fuse_distances(estimates, calibration)[2]  # the tracker's position: the floor anchors


def test_fusion_divides_each_sources_measured_bias_out():
    from hdes.perception.geometry import FusionCalibration, fuse_distances

    calibration = FusionCalibration({"network": 0.1, "ground_plane": 0.05}, {"network": -0.05, "ground_plane": 0.1})
    distance, _, used = fuse_distances({"network": 3.8, "ground_plane": 4.4}, calibration)  # both read 4 m once corrected
    assert distance == pytest.approx(4.0) and used == ("network", "ground_plane")


def test_people_cut_by_the_bottom_edge_get_their_own_bias_where_measured():
    from hdes.perception.geometry import FusionCalibration, fuse_distances

    calibration = FusionCalibration({"network": 0.1, "floor_scale": 0.05}, {"network": 0.02, "floor_scale": 0.01},
                                    rel_bias_cut={"floor_scale": -0.06})
    assert fuse_distances({"floor_scale": 2.82}, calibration, cut=True)[0] == pytest.approx(3.0)
    assert fuse_distances({"floor_scale": 3.03}, calibration, cut=False)[0] == pytest.approx(3.0)
    assert fuse_distances({"network": 3.06}, calibration, cut=True)[0] == pytest.approx(3.0)  # none of its own: rel_bias


GOOD_SIGMA = {"network": 0.1, "ground_plane": 0.05, "height_prior": 0.2}


@pytest.mark.parametrize("stored, fault", [
    ({"rel_sigma": {"ground_plane": 0.05, "height_prior": 0.2}}, "no spread for the network"),
    ({"rel_sigma": {**GOOD_SIGMA, "network": -0.1}}, "a negative spread"),
    ({"rel_sigma": {**GOOD_SIGMA, "network": float("nan")}}, "NaN"),
    ({"rel_sigma": GOOD_SIGMA, "rel_bias": {"network": 0.7}}, "a bias beyond 50 %"),
    ({"rel_sigma": GOOD_SIGMA, "rel_bias": {"lidar": 0.1}}, "an unknown source"),
    ({"rel_sigma": GOOD_SIGMA, "rel_bias_cut": {"floor_scale": -0.6}}, "a cut bias beyond 50 %"),
    ({"rel_sigma": GOOD_SIGMA, "rel_bias_cut": {"lidar": 0.1}}, "a cut bias of an unknown source"),
    ({"rel_sigma": GOOD_SIGMA, "sigma": 1}, "an unknown key"),
    ({"rel_sigma": "0.1"}, "not a table"),
])
def test_a_bad_stored_fusion_calibration_is_one_clear_error(stored, fault):
    from hdes.perception.geometry import FusionCalibration

    with pytest.raises(ValueError, match="recalibrate the weights with benchmarks/tracking_fusion.py --calibrate"):
        FusionCalibration.from_dict(stored)
    assert FusionCalibration.from_dict({"rel_sigma": GOOD_SIGMA, "rel_bias": {"network": 0.02}}).rel_bias == {"network": 0.02}
    assert FusionCalibration.from_dict({"rel_sigma": {**GOOD_SIGMA, "floor_scale": 0.06}}).rel_sigma["floor_scale"] == 0.06


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    summary, score = demo(out, frames=20)
    return out, summary, score


def test_demo_distances_match_ground_truth(demo_run):
    out, summary, score = demo_run
    assert summary.frames == 20
    # loose bounds: they hold for the shipped weights (docs/BENCHMARKS.md) and leave room for better ones
    assert score.matched >= 0.5 * score.person_frames
    assert score.median_rel < 0.15
    result = score.summary()
    assert result["median_abs_rel"]["network"] < 0.2
    by_sources = result["fused_smoothed_by_sources"]  # every matched person-frame, by what its distance fused
    assert sum(group["person_frames"] for group in by_sources.values()) == score.matched
    assert all({"network", "floor_scale"} & set(name.split("+")) for name in by_sources)  # the fusion's anchor
    assert any("floor_scale" in name.split("+") for name in by_sources)  # the shipped calibration fuses the floor scale
    by_edge = result["fused_smoothed_by_bottom_edge"]  # the same person-frames, by whether the feet are in view
    assert set(by_edge) <= {"feet in view", "feet out of view"}
    assert sum(group["person_frames"] for group in by_edge.values()) == score.matched
    assert result["estimates_cut"]["fused_smoothed"] == by_edge.get("feet out of view", {}).get("person_frames", 0)
    by_distance = result["by_true_distance"]  # and by how far they truly are
    assert sum(group["person_frames"] for group in by_distance.values()) == score.matched
    records = [json.loads(line) for line in (out / "people.jsonl").read_text().splitlines()]
    walker_tracks = {p["track_id"] for r in records for p in r["people"] if p["track_age_frames"] >= 10}
    assert walker_tracks  # someone was tracked over half the clip
    approaching = [p for r in records for p in r["people"] if p["too_close"] and p["time_to_contact_s"]]
    assert approaching and all(p["radial_velocity_mps"] < 0 for p in approaching)
    warnings = approach_warnings(out / "people.jsonl")  # what `hdes demo` prints
    assert any("WARNING person #" in line and "approaching at" in line and "contact in" in line
               for line in warnings)


def test_demo_outputs_are_readable(demo_run):
    out, summary, _ = demo_run
    lines = (out / "people.jsonl").read_text().splitlines()
    assert len(lines) == 20
    for line in lines:
        check_schema(line)
    video = cv2.VideoCapture(str(out / "annotated.mp4"))
    count = 0
    while video.read()[0]:
        count += 1
    assert count == 20
    assert (out / "sheet.png").exists()


@pytest.mark.parametrize("input_size", [[], ["--input-size", "240x320"], ["--flip-average"]])
def test_run_finds_the_person_in_a_synthetic_frame_at_the_right_distance(tmp_path, synthetic_frames, capsys,
                                                                         input_size):
    rgb, _, _, record = synthetic_frames[1]
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    k = record.intrinsics
    assert main(["run", str(image), "--json", "--profile", "--intrinsics", f"{k.fx},{k.fy},{k.cx},{k.cy}",
                 "--camera-height", str(record.extra["camera_height_m"]), *input_size]) == 0
    captured = capsys.readouterr()
    frame = check_schema(captured.out.strip().splitlines()[0])
    assert frame["ground_plane"] is not None
    for truth in record.people:
        if truth.pixels < 1000:
            continue
        near = [p for p in frame["people"] if _iou(p["bbox"], truth.bbox) > 0.3]
        assert near and near[0]["distance_m"] == pytest.approx(truth.distance_m, rel=0.25)
    for stage in ("decode", "preprocess", "network", "postprocess", "tracking", "write"):
        assert stage in captured.err  # --profile: one line per stage that ran


def test_a_larger_input_gives_the_masks_and_the_trained_size_gives_the_depth(synthetic_frames):
    from hdes.perception.perceive import Perception, PerceptionConfig

    rgb, _, _, record = synthetic_frames[0]
    k = record.intrinsics
    large, trained = Predictor(input_hw=(240, 320)), Predictor()
    prediction = Perception(large, PerceptionConfig(intrinsics=k.as_tuple())).predict(rgb)
    alone, depth = large.predict(rgb, intrinsics=k), trained.predict(rgb, intrinsics=k).depth_m
    assert prediction.depth_m.shape == alone.depth_m.shape == (2 * depth.shape[0], 2 * depth.shape[1])
    assert np.array_equal(prediction.person_mask, alone.person_mask)
    assert np.allclose(prediction.depth_m, cv2.resize(depth, alone.depth_m.shape[::-1], interpolation=cv2.INTER_LINEAR))
    at_trained = Perception(trained, PerceptionConfig(intrinsics=k.as_tuple())).predict(rgb)
    assert np.array_equal(at_trained.depth_m, depth)  # no second pass at the trained size


def _iou(a, b) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy
    return ix * iy / union


def test_corrupt_frame_in_a_folder_is_reported_and_skipped(tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for name in ("a.png", "c.png", "c.jpg"):  # c.png and c.jpg: both kept, under their full names
        cv2.imwrite(str(folder / name), (rng.random((120, 160, 3)) * 255).astype(np.uint8))
    (folder / "b.png").write_bytes(b"not a png")
    jpeg = cv2.imencode(".jpg", (rng.random((120, 160, 3)) * 255).astype(np.uint8))[1].tobytes()
    (folder / "d.jpg").write_bytes(jpeg[: len(jpeg) // 2])  # truncated
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--warn-distance", "1.5"]) == 0
    captured = capsys.readouterr()
    assert "b.png: unreadable image, skipped" in captured.err
    assert "d.jpg: truncated image (the JPEG stops before its end marker), skipped" in captured.err
    assert "3 frames" in captured.out and "2 unreadable" in captured.out
    lines = (tmp_path / "out" / "people.jsonl").read_text().splitlines()
    assert [check_schema(line)["source"] for line in lines] == ["a.png", "c.jpg", "c.png"]
    assert sorted(p.name for p in (tmp_path / "out" / "annotated").iterdir()) == ["a_png.png", "c_jpg.png",
                                                                                  "c_png.png"]
    # a second run into the same folder would overwrite: refused, nothing touched
    before = (tmp_path / "out" / "people.jsonl").read_bytes()
    assert main(["run", str(folder), "--out", str(tmp_path / "out")]) == 2
    assert "holds an earlier run's outputs" in capsys.readouterr().err
    assert (tmp_path / "out" / "people.jsonl").read_bytes() == before


def test_json_to_stdout_and_single_image(tmp_path, capsys):
    image = tmp_path / "x.jpg"
    cv2.imwrite(str(image), np.full((96, 128, 3), 128, np.uint8))
    assert main(["run", str(image), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and check_schema(out[0])["width"] == 128


def test_without_outputs_each_frame_gets_a_line_on_the_terminal(tmp_path, synthetic_frames, capsys):
    image = tmp_path / "frame.png"
    cv2.imwrite(str(image), cv2.cvtColor(synthetic_frames[1][0], cv2.COLOR_RGB2BGR))
    assert main(["run", str(image)]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith("frame.png: ") and " people: #1 " in line and " m" in line


def _bad_inputs(tmp_path):
    (tmp_path / "file.txt").write_text("x")
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "a.png").write_bytes(b"not a png")
    return tmp_path


@pytest.mark.parametrize("args, code, message", [
    (["run", "7"], 2, "camera 7: could not be opened"),
    (["run", "nowhere.mp4"], 2, "no such file, folder or camera index"),
    (["run", "{tmp}/broken"], 1, "broken: no frame could be processed (1 unreadable)"),
    (["run", "{tmp}/broken", "--out", "{tmp}/file.txt"], 2, "--out {tmp}/file.txt: is a file; give a folder (created if missing)"),
    (["run", "{tmp}/broken", "--camera-pitch", "10"], 2, "--camera-pitch needs --camera-height"),
    (["run", "{tmp}/broken", "--camera-height", "-1"], 2, "--camera-height -1.0 is not a height in metres"),
    (["run", "{tmp}/broken", "--hfov", "500"], 2, "--hfov 500.0 is not a field of view in degrees"),
])
def test_bad_run_inputs_get_one_clear_line(args, code, message, tmp_path, capsys):
    folder = _bad_inputs(tmp_path)
    assert main([a.replace("{tmp}", str(folder)) for a in args]) == code
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and message.replace("{tmp}", str(folder)) in errors[0]


def test_a_run_with_no_readable_frame_leaves_and_lists_no_outputs(tmp_path, capsys):
    folder = _bad_inputs(tmp_path)
    assert main(["run", str(folder / "broken"), "--out", str(folder / "out")]) == 1
    assert not (folder / "out").exists()
    assert "out" not in capsys.readouterr().out



def test_a_run_that_fails_mid_stream_ends_its_threads(tmp_path, synthetic_frames, monkeypatch):
    """Capture and the network stop before the error reaches the caller: a thread left in native code
    when the interpreter exits aborts the process."""
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(8):
        cv2.imwrite(str(frames / f"{i}.png"), cv2.cvtColor(synthetic_frames[i % 2][0], cv2.COLOR_RGB2BGR))
    predictor = Predictor()
    calls = []

    def fails_on_the_third(rgb, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("backend failed")
        return Predictor.predict(predictor, rgb, **kwargs)

    monkeypatch.setattr(predictor, "predict", fails_on_the_third)
    before = set(threading.enumerate())
    with pytest.raises(RuntimeError, match="backend failed"):
        run(str(frames), predictor, RunConfig(out=tmp_path / "out", draw=False))
    assert [t for t in threading.enumerate() if t not in before and t.is_alive()] == []


def test_a_refused_run_exits_cleanly_as_a_process(tmp_path, synthetic_frames):
    """One error line and exit code 2, nothing else on stderr (no abort at exit)."""
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "0.png"), cv2.cvtColor(synthetic_frames[0][0], cv2.COLOR_RGB2BGR))
    done = subprocess.run([sys.executable, "-m", "hdes.cli", "run", str(frames), "--no-draw", "--out",
                           str(tmp_path / "out"), "--hfov", "500"], capture_output=True, text=True, timeout=120)
    assert (done.returncode, done.stderr.strip()) == (2, "hdes run: error: --hfov 500.0 is not a field of "
                                                          "view in degrees")
