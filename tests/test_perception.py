"""People from a weak network's masks and tracks over them: small blobs, broken bodies, flickering
false people and weak detections (scripted masks and clips with known answers)."""

from dataclasses import replace

import numpy as np
import pytest

from colour_model import colour_predictor, person_frame
from hdes.perception.people import PeopleConfig, Person, find_people, intrinsics_for
from hdes.perception.perceive import Perception, PerceptionConfig
from hdes.perception.tracking import PersonTracker, TrackerConfig

K = intrinsics_for(160, 120, hfov_deg=60.0)  # fx = fy = 138.6 px


def _scene(*blobs) -> tuple[np.ndarray, np.ndarray]:
    """(120, 160) depth (wall at 6 m) and mask with one (y0, y1, x0, x1, depth_m) box per blob."""
    depth = np.full((120, 160), 6.0, np.float32)
    mask = np.zeros((120, 160), bool)
    for y0, y1, x0, x1, z in blobs:
        depth[y0:y1, x0:x1] = z
        mask[y0:y1, x0:x1] = True
    return depth, mask


@pytest.mark.parametrize("blobs, boxes", [
    # a 0.26 m blob at 3 m (a cushion the mask took for a person) is dropped; a person 1.7 m tall is not
    ([(40, 52, 20, 30, 3.0), (20, 100, 80, 100, 3.0)], [(80, 20, 100, 100)]),
    # the same small blob cut by the image border may be the visible part of a person: kept
    ([(0, 12, 20, 30, 3.0)], [(20, 0, 30, 12)]),
    # torso and legs 15 % apart in depth, legs narrower and 5 rows lower: one person
    ([(20, 60, 60, 80, 3.0), (65, 100, 62, 74, 3.45)], [(60, 20, 80, 100)]),
    # one person behind the other (2 m and 4 m), boxes stacked: two people, nearest first
    ([(50, 110, 60, 80, 2.0), (20, 48, 62, 76, 4.0)], [(60, 50, 80, 110), (62, 20, 76, 48)]),
    # parts at one depth whose joint box would be 3.5 m tall at 4 m: not one person
    ([(0, 56, 60, 74, 4.0), (62, 119, 60, 74, 4.0)], [(60, 0, 74, 56), (60, 62, 74, 119)]),
    # two people shoulder to shoulder at 3 m (one blob, two heads 0.43 m apart): cut between the heads
    ([(20, 30, 58, 66, 3.0), (30, 100, 52, 72, 3.0), (20, 30, 78, 86, 3.0), (30, 100, 72, 92, 3.0)],
     [(72, 20, 92, 100), (52, 20, 72, 100)]),
    # one person with an arm out and up (a "head" 0.76 m wide of the body's): the arm ends at the shoulder
    ([(20, 30, 66, 74, 3.0), (30, 100, 60, 80, 3.0), (30, 34, 80, 95, 3.0), (5, 34, 91, 95, 3.0)],
     [(60, 5, 95, 100)]),
])
def test_people_from_a_broken_mask(blobs, boxes):
    depth, mask = _scene(*blobs)
    people, instances = find_people(depth, mask, K)
    assert [p.bbox for p in people] == boxes
    assert set(np.unique(instances)) == set(range(len(people) + 1))


@pytest.mark.parametrize("piece_min_inside, boxes", [(0.5, [(60, 20, 80, 100)]), (1.1, [(60, 20, 80, 100), (66, 40, 71, 61)])])
def test_a_piece_inside_a_persons_box_is_not_a_person(piece_min_inside, boxes):
    """A person at 3 m with mask pixels between arm and torso that carry the wall's depth (6 m): the
    depth jump parts them from the body, and their box lies within the person's."""
    depth, mask = _scene((20, 100, 60, 80, 3.0), (40, 60, 66, 70, 6.0))
    people, instances = find_people(depth, mask, K, config=PeopleConfig(piece_min_inside=piece_min_inside))
    assert [p.bbox for p in people] == boxes
    assert set(np.unique(instances)) == set(range(len(people) + 1))


def test_min_extent_is_a_config_field():
    depth, mask = _scene((40, 52, 20, 30, 3.0))
    assert find_people(depth, mask, K)[0] == []
    assert len(find_people(depth, mask, K, config=PeopleConfig(min_extent_m=0.2))[0]) == 1


def _detection(z_m: float, box, score: float = 0.9) -> Person:
    return Person(id=1, distance_m=z_m, nearest_m=z_m, centroid_m=(0.0, 0.0, z_m), bearing_deg=0.0, bbox=box,
                  pixels=400, too_close=False, distance_raw_m=z_m, score=score)


def test_tracks_are_confirmed_before_they_are_reported_and_weak_detections_only_continue_them():
    tracker = PersonTracker(TrackerConfig(min_hits=3, new_track_score=0.75))
    for step in range(3):  # a stream's first min_hits frames report every track at once: start empty
        tracker.update([], 0.1 * step)
    reported = []
    for step in range(3, 11):
        people = [_detection(4.0 - 0.1 * step, (100, 40, 120, 120), score=0.9 if step < 7 else 0.6)]
        if step in (5, 8):  # a false person for one frame, twice
            people.append(_detection(6.0, (10, 10, 20, 30)))
        people.append(_detection(2.0, (200, 40, 230, 120), score=0.6))  # weak from the start: never a track
        reported.append([(p.track_id, p.bbox[0]) for p in tracker.update(people, 0.1 * step)])
    assert reported[:2] == [[], []]  # two hits: not yet confirmed
    assert all(frame == [(1, 100)] for frame in reported[2:])  # the weak frames 7..10 continue track 1


def test_a_person_with_a_flickering_fragment_keeps_one_track_and_gets_no_twin():
    """Scripted clip: a person walks from 5 m to 3 m; every third frame a blob beside them flickers
    and in two frames the legs come apart from the torso (a weak network's mask)."""
    perception = Perception(colour_predictor(), PerceptionConfig(hfov_deg=60.0))
    tracks, counts = set(), []
    for step in range(12):
        z = 5.0 - 0.2 * step
        rgb = person_frame(people=((56, 72, z),))
        if step % 3 == 1:
            rgb[40:50, 100:108] = (255, round(4.0 * 25.5), 0)  # a 0.3 m blob at 4 m
        if step in (4, 8):
            rgb[60:64, 56:72] = (0, round(6.0 * 25.5), 0)  # the mask broken at the waist
        people = perception(rgb, 0.1 * step).people
        counts.append(len(people))
        tracks |= {p.track_id for p in people}
    assert counts == [1] * 12 and len(tracks) == 1
    assert people[0].distance_m == pytest.approx(z, rel=0.05)
    assert people[0].radial_velocity_mps == pytest.approx(-2.0, abs=0.3)


def test_a_track_carries_its_persons_geometry_scale_into_frames_the_network_alone_measures():
    """Five frames with the floor (fused 10 % nearer than the network), then the feet leave the image:
    the network's distance is rescaled by the learnt ratio, and the sources say so."""
    tracker = PersonTracker(TrackerConfig(min_hits=1, scale_gain=0.5))
    for step in range(5):
        fused = replace(_detection(3.6, (40, 20, 60, 100)), distance_sources_m={"network": 4.0, "ground_plane": 3.6},
                        distance_sources=("network", "ground_plane"))
        tracker.update([fused], 0.1 * step)
    alone = replace(_detection(4.0, (40, 20, 60, 100)), centroid_m=(0.2, 0.0, 4.0), distance_sources_m={"network": 4.0})
    (person,) = tracker.update([alone], 0.5)
    assert person.distance_raw_m == pytest.approx(3.6) and person.centroid_m == pytest.approx((0.18, 0.0, 3.6))
    assert person.distance_sources == ("network", "track_scale") and person.distance_sources_m["track_scale"] == pytest.approx(3.6)
    (plain,) = PersonTracker(TrackerConfig(min_hits=1, scale_gain=0.0)).update([alone], 0.0)
    assert plain.distance_raw_m == 4.0 and plain.distance_sources == ("network",)


def test_a_track_matched_on_other_positions_reports_its_own_distance_and_velocity():
    """The tracker filters positions 5 % farther than the reported distances (hdes run's two fusions):
    it reports the reported scale, approaching at 1 m/s, and the frames the network alone measures
    follow both the geometry scale and that ratio."""
    tracker = PersonTracker(TrackerConfig(min_hits=1, velocity_after_frames=3))
    for step in range(10):
        z = 4.0 - 0.1 * step  # reported
        person = replace(_detection(z, (40, 20, 60, 100)), distance_sources_m={"network": 1.1 * z, "ground_plane": z},
                         distance_sources=("network", "ground_plane"))
        (reported,) = tracker.update([person], 0.1 * step, positions_m=[(0.0, 0.0, 1.05 * z)])
    assert tracker.tracks[0].state[2] == pytest.approx(1.05 * z, rel=0.02)  # the filter holds the matched positions
    assert reported.distance_m == pytest.approx(z, rel=0.02)
    assert reported.radial_velocity_mps == pytest.approx(-1.0, abs=0.15)
    alone = replace(_detection(1.1 * 3.0, (40, 20, 60, 100)), distance_sources_m={"network": 3.3})
    (person,) = tracker.update([alone], 1.0, positions_m=[(0.0, 0.0, 3.3)])
    assert person.distance_raw_m == pytest.approx(3.0, rel=0.01)  # 3.3 m x (1.05 / 1.1) x (1 / 1.05)
    assert tracker.tracks[0].state[2] == pytest.approx(1.05 * 3.0, rel=0.03)
