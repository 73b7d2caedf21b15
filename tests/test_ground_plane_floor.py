"""benchmarks/ground_plane_floor.py: the ground-plane distance from exact masks, people cut by the
bottom edge left out."""

import json

import numpy as np
from conftest import load_script

from hdes.data.format import FORMAT, FrameRecord, Intrinsics, PersonRecord, depth_to_png, write_png, write_text
from hdes.data.splits import finalize
from hdes.perception.geometry import GroundPlane

ground_plane_floor = load_script("benchmarks/ground_plane_floor.py")


def test_a_person_standing_on_the_floor_is_measured_exactly_at_both_sizes(tmp_path):
    h, w, f, height_m = 240, 320, 259.0, 1.2
    k = Intrinsics(f, f, (w - 1) / 2, (h - 1) / 2)
    depth = GroundPlane.from_mounting(height_m, 0.0).depth_map(k, (h, w))  # the floor, 0 above the horizon
    depth[depth == 0] = 6.0  # a wall
    mask = np.zeros((h, w), np.uint8)
    distance = f * height_m / (220 - k.cy - 0.5)  # the floor at the lower edge of row 219
    mask[120:220, 100:120] = 1  # standing, the feet in view
    mask[150:, 200:230] = 2  # cut by the bottom edge: no foot point
    depth[mask == 1] = distance
    depth[mask == 2] = 1.5
    root = tmp_path / "floor"
    write_text(root / "dataset.json", json.dumps({"format": FORMAT, "name": "floor", "max_depth_m": 10.0}))
    write_png(root / "rgb" / "000000.png", np.zeros((h, w, 3), np.uint8))
    write_png(root / "depth" / "000000.png", depth_to_png(depth))
    write_png(root / "mask" / "000000.png", mask)
    people = (PersonRecord(1, distance, (0.0, 0.0, distance), 2000, (100, 120, 120, 220)),
              PersonRecord(2, 1.5, (0.0, 0.0, 1.5), 2700, (200, 150, 230, 240)))
    extra = {"camera_height_m": height_m, "camera_pitch_deg": 0.0, "activities": {"1": "stand", "2": "walk"}}
    write_text(root / "records" / "000000.json", FrameRecord("000000", "s", w, h, k, people, extra).to_json())
    finalize(root)

    errors = ground_plane_floor.person_errors(root)
    assert set(errors) == {"frame", "model"}
    for values in errors.values():
        assert [activity for activity, _ in values] == ["stand"]
        assert abs(values[0][1]) < 1e-3
