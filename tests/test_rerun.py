"""`hdes run --rerun`: the .rrd recording read back with rerun's RrdReader."""

import json
import sys
from collections import defaultdict

import cv2
import numpy as np
import pytest

from colour_model import colour_predictor, person_frame
from hdes.cli import main


def write_frames(folder, count=3):
    folder.mkdir()
    for i in range(count):
        rgb = person_frame(people=((10 + 6 * i, 40 + 6 * i, 4.0 - 0.4 * i), (90, 120, 2.0)))
        cv2.imwrite(str(folder / f"{i:03d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def read_recording(path) -> dict:
    """{entity path: {component column: [value per row]}, plus "frame": [frame index per row]}."""
    import rerun as rr

    columns = defaultdict(lambda: defaultdict(list))
    for chunk in rr.chunk.RrdReader(path).store().stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name not in ("rerun.controls.RowId", "log_time", "time"):
                columns[chunk.entity_path][name] += batch.column(name).to_pylist()
    return columns


def test_recording_has_image_depth_people_and_distances(tmp_path):
    pytest.importorskip("rerun", reason="hdes[rerun] is not installed")
    from hdes.outputs.rerun_recording import RerunRecording
    from hdes.perception.pipeline import RunConfig, run

    write_frames(tmp_path / "frames")
    path = tmp_path / "run.rrd"
    summary = run(str(tmp_path / "frames"), colour_predictor(), RunConfig(out=tmp_path / "out", draw=False),
                  sinks=[RerunRecording(path)])
    assert summary.frames == 3 and path.exists() and not (tmp_path / "run.rrd.partial").exists()
    records = [json.loads(line) for line in (tmp_path / "out" / "people.jsonl").read_text().splitlines()]
    recording = read_recording(path)

    tracks = sorted({p["track_id"] for r in records for p in r["people"]})
    per_frame = ["/world/camera", "/world/camera/image", "/world/camera/depth", "/world/camera/people",
                 "/world/people/points", "/world/people/centroids"]
    assert set(recording) >= {"/world", *per_frame, *(f"/distance/{t}" for t in tracks)}
    for entity in per_frame:
        assert recording[entity]["frame"] == [0, 1, 2], entity
    for track in tracks:  # a distance time series per track, equal to the JSON lines'
        expected = [p["distance_m"] for r in records for p in r["people"] if p["track_id"] == track]
        got = [values[0] for values in recording[f"/distance/{track}"]["Scalars:scalars"]]
        assert got == pytest.approx(expected)
    labels = recording["/world/camera/people"]["Boxes2D:labels"][0]
    assert labels == [f"{p['track_id']}: {p['distance_m']:.2f} m" for p in records[0]["people"]]
    points = np.array(recording["/world/people/points"]["Points3D:positions"][0])
    assert points.shape[1] == 3 and set(np.round(points[:, 2], 3)) == {2.0, 4.0}  # the two people's depths
    centroids = recording["/world/people/centroids"]["Points3D:positions"][0]
    assert np.allclose(centroids, [p["centroid_m"] for p in records[0]["people"]], atol=1e-4)


def test_missing_extra_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)
    write_frames(tmp_path / "frames", count=1)
    assert main(["run", str(tmp_path / "frames"), "--rerun", str(tmp_path / "x.rrd")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert errors == ["hdes run: error: rerun recordings need the rerun-sdk package: pip install 'hdes[rerun]'"]
    assert not (tmp_path / "x.rrd").exists()
