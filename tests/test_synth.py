"""The synthetic generator end to end: every preset, `hdes data check`, determinism and resume."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hdes.cli import main
from hdes.data.format import frame_paths, read_depth_m, read_index, read_mask, read_rgb
from hdes.data.synth.generator import SynthConfig, generate

SMALL = dict(width=160, height=120, sequence_length=2)


def tree_bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("preset", ["cad60", "cad120", "epfl", "robot"])
def test_each_preset_generates_a_valid_dataset(tmp_path, preset, capsys):
    out = tmp_path / preset
    assert main(["data", "synth", "--out", str(out), "--preset", preset, "--frames", "4", "--width", "160",
                 "--height", "120", "--sequence-length", "2", "--seed", "7"]) == 0
    assert main(["data", "check", str(out)]) == 0
    report = capsys.readouterr().out
    assert "frames       4 in 2 sequences" in report and "160x120" in report
    records = read_index(out)
    for record in records:
        depth = read_depth_m(frame_paths(out, record.frame)["depth"])
        mask = read_mask(frame_paths(out, record.frame)["mask"])
        assert 0 < depth.max() <= {"cad60": 9.757, "cad120": 12.4, "epfl": 8.0, "robot": 10.0}[preset]
        for person in record.people:
            pixels = mask == person.id
            assert pixels.sum() == person.pixels
            # distance is the median exact depth of the person's pixels: sensor depth agrees closely
            measured = depth[pixels & (depth > 0)]
            assert abs(np.median(measured) - person.distance_m) < 0.05 * person.distance_m
    if preset in ("cad60", "cad120"):
        assert all(len(r.people) <= 1 for r in records)


@pytest.mark.parametrize("randomize", [False, True])
def test_same_seed_is_bit_identical_across_worker_counts(tmp_path, randomize):
    one = tmp_path / "one"
    two = tmp_path / "two"
    generate(SynthConfig(frames=6, seed=3, randomize=randomize, **SMALL), one, workers=1, progress=False)
    generate(SynthConfig(frames=6, seed=3, randomize=randomize, **SMALL), two, workers=2, progress=False)
    a, b = tree_bytes(one), tree_bytes(two)
    a.pop("dataset.json"), b.pop("dataset.json")  # holds the folder name
    assert a == b
    other = tmp_path / "other"
    generate(SynthConfig(frames=2, seed=4, randomize=randomize, **SMALL), other, workers=1, progress=False)
    assert (other / "rgb/000000.png").read_bytes() != (one / "rgb/000000.png").read_bytes()


def test_randomized_cameras_vary_and_are_recorded(tmp_path):
    out = tmp_path / "varied"
    generate(SynthConfig(frames=12, seed=11, randomize=True, **SMALL), out, progress=False)
    records = read_index(out)
    focal = {round(r.intrinsics.fx, 3) for r in records}
    hfov = [2 * np.degrees(np.arctan(160 / (2 * f))) for f in focal]
    assert len(focal) == 6 and all(45 <= h <= 100 for h in hfov)  # one camera per 2-frame sequence
    heights = [r.extra["camera_height_m"] for r in records]
    assert all(0.25 <= h <= 2.6 for h in heights) and max(heights) - min(heights) > 0.2
    assert all(abs(r.extra["camera_roll_deg"]) <= 5.01 for r in records)
    assert max(len(r.extra["activities"]) for r in records) >= 2  # several people planned in some sequences


def test_disjoint_ranges_merge_into_the_full_dataset(tmp_path):
    full, parts = tmp_path / "full", tmp_path / "parts"
    generate(SynthConfig(frames=4, seed=2, **SMALL), full, progress=False)
    generate(SynthConfig(frames=2, start=2, seed=2, **SMALL), parts, progress=False)
    generate(SynthConfig(frames=2, start=0, seed=2, **SMALL), parts, progress=False)
    a, b = tree_bytes(full), tree_bytes(parts)
    a.pop("dataset.json"), b.pop("dataset.json")
    assert a == b


def test_other_options_into_the_same_folder_are_refused(tmp_path, capsys):
    out = tmp_path / "d"
    generate(SynthConfig(frames=1, **SMALL), out, progress=False)
    assert main(["data", "synth", "--out", str(out), "--frames", "1", "--seed", "9"]) == 2
    assert "generated with other options" in capsys.readouterr().err


@pytest.mark.slow
def test_killed_run_resumes_to_the_same_dataset(tmp_path):
    reference, resumed = tmp_path / "reference", tmp_path / "resumed"
    generate(SynthConfig(frames=12, seed=5, **SMALL), reference, progress=False)
    command = [sys.executable, "-m", "hdes.cli", "data", "synth", "--out", str(resumed), "--frames", "12",
               "--seed", "5", "--width", "160", "--height", "120", "--sequence-length", "2"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((resumed / "records").glob("*.json"))) < 3:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    finished = sorted((resumed / "records").glob("*.json"))
    assert 3 <= len(finished) < 12, "the run should have been killed part-way"
    for record in finished:  # every recorded frame is complete and readable
        paths = frame_paths(resumed, record.stem)
        read_rgb(paths["rgb"]), read_depth_m(paths["depth"]), read_mask(paths["mask"])
    rendered = generate(SynthConfig(frames=12, seed=5, **SMALL), resumed, progress=False)
    assert rendered == 12 - len(finished)
    a, b = tree_bytes(reference), tree_bytes(resumed)
    a.pop("dataset.json"), b.pop("dataset.json")
    assert a == b  # stale temp files of the killed frame are gone too


def test_person_distance_puts_people_near_the_camera(tmp_path, capsys):
    out = tmp_path / "near"
    near = SynthConfig(frames=6, seed=9, person_distance_m=(0.4, 1.2), **SMALL)
    generate(near, out, progress=False)
    distances = [p.distance_m for r in read_index(out) for p in r.people]
    assert len(distances) == 6 and max(distances) < 1.5 and min(distances) < 1.0  # cad60's own range: 1.0-4.5
    assert generate(near, out, progress=False) == 0  # the option reads back from dataset.json as it was written
    with pytest.raises(ValueError, match="other options"):
        generate(SynthConfig(frames=6, seed=9, person_distance_m=(0.5, 1.2), **SMALL), out, progress=False)
    assert main(["data", "synth", "--out", str(tmp_path / "bad"), "--person-distance", "2", "1"]) != 0
    assert "0.35 <= MIN < MAX" in capsys.readouterr().err and not (tmp_path / "bad").exists()


def test_who_bodies_change_the_people_only(tmp_path):
    """--body-heights who draws the same random numbers: the same scenes, people of other sizes."""
    uniform, who = tmp_path / "uniform", tmp_path / "who"
    generate(SynthConfig(frames=2, seed=5, **SMALL), uniform, progress=False)
    generate(SynthConfig(frames=2, seed=5, body_heights="who", **SMALL), who, progress=False)
    generate(SynthConfig(frames=2, seed=5, body_heights="who", **SMALL), tmp_path / "again", workers=2, progress=False)
    assert tree_bytes(who)["rgb/000001.png"] == tree_bytes(tmp_path / "again")["rgb/000001.png"]
    for a, b in zip(read_index(uniform), read_index(who)):
        assert a.extra["camera_height_m"] == b.extra["camera_height_m"] and len(a.people) == len(b.people)
        assert [p.bbox for p in a.people] != [p.bbox for p in b.people]
        background = (read_mask(frame_paths(uniform, a.frame)["mask"]) == 0) & (read_mask(frame_paths(who, b.frame)["mask"]) == 0)
        same = read_depth_m(frame_paths(uniform, a.frame)["depth"]) == read_depth_m(frame_paths(who, b.frame)["depth"])
        assert same[background].mean() > 0.9  # the room (the sensor's shadows and dropouts beside people differ)
    with pytest.raises(ValueError, match="body-heights"):
        SynthConfig(body_heights="tall")


def test_who_calibration_keeps_the_quantile_and_makes_adults_adults():
    from hdes.data.synth.bodies import ADULT_AGE_WHO, PersonLook, who_calibrated

    draws = [np.random.default_rng(7) for _ in range(2)]
    uniform, who = PersonLook.sample(draws[0]), PersonLook.sample(draws[1], "who")
    assert draws[0].random() == draws[1].random()  # the same random numbers consumed
    assert uniform.shirt == who.shirt and uniform.phenotype["gender"] == who.phenotype["gender"]
    adult = {"gender": 0.2, "age": 0.45, "muscle": 0.5, "weight": 0.5, "height": 0.15, "proportions": 0.5}
    dials = [who_calibrated({**adult, "height": h}, child=False)["height"] for h in (0.15, 0.5, 0.85)]
    assert dials == sorted(dials) and 0.2 < dials[1] < 0.5  # the median man's dial, not uniform's 0.5
    assert who_calibrated(adult, child=False)["age"] == ADULT_AGE_WHO[0]
    assert who_calibrated({**adult, "age": 0.95}, child=False)["age"] == pytest.approx(ADULT_AGE_WHO[1])
    assert who_calibrated({**adult, "age": 0.3}, child=True)["age"] == 0.3


def test_folder_from_before_an_option_existed_is_accepted(tmp_path):
    import json

    out = tmp_path / "old"
    generate(SynthConfig(frames=1, **SMALL), out, progress=False)
    meta = json.loads((out / "dataset.json").read_text())
    del meta["synthetic"]["scenario"]  # written by a version without the option
    (out / "dataset.json").write_text(json.dumps(meta))
    assert generate(SynthConfig(frames=2, **SMALL), out, progress=False) == 1


def _children(pid: int) -> set[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return {int(p) for p in path.read_text().split()} if path.exists() else set()


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc to find the workers")
def test_workers_end_with_a_killed_run(tmp_path):
    """kill -9 of `hdes data synth` leaves no worker rendering on, orphaned."""
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "hdes.cli", "data", "synth", "--out", str(out), "--frames", "40",
               "--workers", "2", "--width", "96", "--height", "72", "--sequence-length", "2"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 180
    while time.time() < deadline and len(list((out / "records").glob("*.json"))) < 2:
        time.sleep(0.1)
    workers = _children(process.pid)
    assert len(workers) >= 2
    process.kill()
    process.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() and
                                         "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2] for w in workers):
        time.sleep(0.2)
    alive = [w for w in workers if Path(f"/proc/{w}").exists()
             and Path(f"/proc/{w}/stat").read_text().split()[2] != "Z"]
    assert not alive, f"workers still running after the kill: {alive}"
    assert "Traceback" not in process.stderr.read().decode()
