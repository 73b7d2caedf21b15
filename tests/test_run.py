"""`hdes run` and `hdes demo`: people from depth + masks, the pipeline, outputs and failures."""

import json

import cv2
import numpy as np
import pytest

from hdes.cli import main
from hdes.perception.demo import demo
from hdes.perception.people import find_people, intrinsics_for

PERSON_KEYS = {"id": int, "distance_m": float, "nearest_m": float, "centroid_m": list, "bearing_deg": float,
               "bbox": list, "pixels": int, "too_close": bool}
FRAME_KEYS = {"frame": int, "source": str, "timestamp_s": float, "latency_ms": float, "width": int, "height": int,
              "people": list}


def check_schema(line: str) -> dict:
    record = json.loads(line)
    assert set(record) == set(FRAME_KEYS)
    for key, kind in FRAME_KEYS.items():
        assert isinstance(record[key], kind), key
    for person in record["people"]:
        assert set(person) == set(PERSON_KEYS)
        for key, kind in PERSON_KEYS.items():
            assert isinstance(person[key], kind) or (kind is float and isinstance(person[key], int)), key
        assert len(person["centroid_m"]) == 3 and len(person["bbox"]) == 4
    return record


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


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    summary, score = demo(out, frames=20)
    return out, summary, score


def test_demo_distances_match_ground_truth(demo_run):
    out, summary, score = demo_run
    assert summary.frames == 20
    # measured on the shipped weights (docs/MODEL_CARD.md): 29 of 38 person-frames matched, median
    # relative distance error 7.9 %; the bounds leave margin for another CPU's rounding
    assert score.matched >= 20
    assert score.median_rel < 0.15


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


def test_corrupt_frame_in_a_folder_is_reported_and_skipped(tmp_path, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for name in ("a.png", "c.png"):
        cv2.imwrite(str(folder / name), (rng.random((120, 160, 3)) * 255).astype(np.uint8))
    (folder / "b.png").write_bytes(b"not a png")
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--warn-distance", "1.5"]) == 0
    captured = capsys.readouterr()
    assert "b.png: unreadable image, skipped" in captured.err
    assert "2 frames" in captured.out and "1 unreadable" in captured.out
    lines = (tmp_path / "out" / "people.jsonl").read_text().splitlines()
    assert [check_schema(line)["source"] for line in lines] == ["a", "c"]
    assert sorted(p.name for p in (tmp_path / "out" / "annotated").iterdir()) == ["a.png", "c.png"]


def test_json_to_stdout_and_single_image(tmp_path, capsys):
    image = tmp_path / "x.jpg"
    cv2.imwrite(str(image), np.full((96, 128, 3), 128, np.uint8))
    assert main(["run", str(image), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and check_schema(out[0])["width"] == 128


@pytest.mark.parametrize("source, message", [("7", "camera 7: could not be opened"),
                                             ("nowhere.mp4", "no such file, folder or camera index")])
def test_missing_sources_are_clear_errors(source, message, capsys):
    assert main(["run", source]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and message in errors[0]
