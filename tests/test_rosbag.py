"""`hdes run --bag`: ROS 2 bags read back with rosbags (and the MCAP file with mcap-ros2-support)."""

import json
import math
import sys

import cv2
import numpy as np
import pytest

pytest.importorskip("rosbags", reason="hdes[ros] is not installed")
from colour_model import colour_predictor, person_frame  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

from hdes.cli import main  # noqa: E402
from hdes.outputs.rosbag import TOPICS, BagWriter, hdes_typestore  # noqa: E402
from hdes.perception.pipeline import RunConfig, run  # noqa: E402

#: Person message field <- JSON-lines person key (every key but distance_sources_m, a dict)
SCALAR_FIELDS = ["id", "distance_m", "distance_raw_m", "nearest_m", "bearing_deg", "radial_velocity_mps",
                 "time_to_contact_s", "track_age_frames", "pixels", "too_close"]


def write_frames(folder, count=3):
    """A person walking toward the camera and to the right, and a second one standing still."""
    folder.mkdir()
    frames = []
    for i in range(count):
        rgb = person_frame(people=((10 + 6 * i, 40 + 6 * i, 4.0 - 0.4 * i), (90, 120, 2.0)))
        cv2.imwrite(str(folder / f"{i:03d}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        frames.append(rgb)
    return frames


def read_bag(path):
    """{topic: [(bag timestamp ns, message)]} and {topic: msgtype}."""
    store = hdes_typestore()
    messages, types = {}, {}
    with Reader(path) as reader:
        for connection, timestamp, raw in reader.messages():
            types[connection.topic] = connection.msgtype
            messages.setdefault(connection.topic, []).append(
                (timestamp, store.deserialize_cdr(raw, connection.msgtype)))
    return messages, types


def image_array(message) -> np.ndarray:
    dtype = {"rgb8": np.uint8, "mono8": np.uint8, "32FC1": np.dtype("<f4")}[message.encoding]
    array = np.frombuffer(message.data.tobytes(), dtype)
    return array.reshape(message.height, message.width, -1).squeeze(-1) if message.encoding != "rgb8" else \
        array.reshape(message.height, message.width, 3)


@pytest.mark.parametrize("name", ["people.mcap", "people_bag"])
def test_bag_round_trip(tmp_path, name):
    frames = write_frames(tmp_path / "frames")
    predictor = colour_predictor()
    bag = tmp_path / name
    summary = run(str(tmp_path / "frames"), predictor, RunConfig(out=tmp_path / "out"), sinks=[BagWriter(bag)])
    assert summary.frames == 3 and str(bag) in summary.outputs
    assert not list(tmp_path.glob(".*.partial"))  # the MCAP file was moved into place
    records = [json.loads(line) for line in (tmp_path / "out" / "people.jsonl").read_text().splitlines()]
    messages, types = read_bag(bag)

    assert types == {topic: msgtype for topic, msgtype in TOPICS.values()}
    for topic, _ in TOPICS.values():
        assert [t for t, _ in messages[topic]] == [round(r["timestamp_s"] * 1e9) for r in records], topic
        assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in messages[topic]] == \
               [t for t, _ in messages[topic]]
    for i, rgb in enumerate(frames):
        expected = predictor.predict(rgb, full_resolution=True)
        assert np.array_equal(image_array(messages["/camera/image_raw"][i][1]), rgb)
        assert np.array_equal(image_array(messages["/hdes/depth"][i][1]), expected.depth_m)
        assert np.array_equal(image_array(messages["/hdes/person_mask"][i][1]) == 255, expected.person_mask)
        info = messages["/camera/camera_info"][i][1]
        assert (info.width, info.height) == (128, 96) and info.k[2] == pytest.approx(63.5)

    tracks = set()
    for record, (_, array) in zip(records, messages["/hdes/people"]):
        assert len(array.people) == len(record["people"]) == 2
        for person, message in zip(record["people"], array.people):
            for key in SCALAR_FIELDS:
                value = getattr(message, key)
                assert (math.isnan(value) if person[key] is None else value == person[key]), key
            assert message.track_id == person["track_id"] is not None
            tracks.add(message.track_id)
            assert [message.centroid.x, message.centroid.y, message.centroid.z] == person["centroid_m"]
            assert message.bbox.tolist() == person["bbox"]
            assert list(message.distance_sources) == person["distance_sources"]
    assert len(tracks) == 2  # two people, tracked over the three frames
    assert records[-1]["people"][1]["distance_m"] < records[0]["people"][1]["distance_m"]


def test_mcap_decodes_without_rosbags(tmp_path):
    """Foxglove and ros2 read the schemas inside the file: decode it with mcap-ros2-support alone."""
    reader = pytest.importorskip("mcap_ros2.reader")
    write_frames(tmp_path / "frames", count=2)
    bag = tmp_path / "x.mcap"
    run(str(tmp_path / "frames"), colour_predictor(), RunConfig(json_stdout=True), sinks=[BagWriter(bag)])
    decoded = list(reader.read_ros2_messages(str(bag)))
    assert sorted({m.channel.topic for m in decoded}) == sorted(topic for topic, _ in TOPICS.values())
    people = [m.ros_msg.people for m in decoded if m.channel.topic == "/hdes/people"]
    assert len(people) == 2 and people[0][0].distance_m == pytest.approx(2.0, abs=1e-3)


def test_cli_bag_with_the_shipped_model(tmp_path, capsys):
    write_frames(tmp_path / "frames", count=2)
    bag = tmp_path / "run"
    assert main(["run", str(tmp_path / "frames"), "--bag", str(bag), "--json"]) == 0
    assert str(bag) in capsys.readouterr().err
    messages, _ = read_bag(bag)
    assert {topic: len(items) for topic, items in messages.items()} == {t: 2 for t, _ in TOPICS.values()}
    # the same bag path again: refused before any frame is processed, nothing overwritten
    assert main(["run", str(tmp_path / "frames"), "--bag", str(bag)]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 1 and "already exists" in errors[0]


def test_missing_extra_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags", None)
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    write_frames(tmp_path / "frames", count=1)
    assert main(["run", str(tmp_path / "frames"), "--bag", str(tmp_path / "x.mcap")]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert errors == ["hdes run: error: ROS 2 bags need the rosbags package: pip install 'hdes[ros]'"]
