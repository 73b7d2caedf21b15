"""Bad input gets one clear line, naming the file or flag and the fix, and a non-zero exit.

Table-driven: a new case is one row. CLI_CASES rows are (argv, a fragment of the one line printed,
exit code); {name} in argv is replaced by a path from the `files` fixture. API_CASES rows are
(a call on `api`, exception type, fragment of its message).
"""

import shlex
import socket
import subprocess
import sys
import warnings

import cv2
import numpy as np
import pytest
import torch

from hdes.cli import main
from hdes.data.format import Intrinsics, frame_paths, read_depth_m, read_index, write_png, write_text
from hdes.data.splits import finalize
from hdes.deploy.predictor import Predictor, default_model_path
from hdes.deploy.processing import as_batch
from hdes.engine.checkpoint import load_checkpoint, save_weights

from conftest import write_tiny_dataset

NO_GPU = not torch.cuda.is_available()

CLI_CASES = [
    # wrong depth units: data check, train and eval all refuse them with the same line
    ("data check {metres}", "depth looks like metres (deepest 4); store millimetres", 2),
    ("train --data {metres} --out {tmp}/run-metres --workers 0 --max-steps 1", "depth looks like metres", 2),
    ("eval --ckpt {weights} --data {metres} --workers 0", "depth looks like metres", 2),
    ("data check {tenth_mm}", "depth up to 40.000 m, beyond the dataset's max_depth_m 10 m", 2),
    ("train --data {tenth_mm} --out {tmp}/run-tenth --workers 0 --max-steps 1", "beyond the dataset's max_depth_m", 2),
    ("eval --ckpt {weights} --data {tenth_mm} --workers 0", "beyond the dataset's max_depth_m", 2),
    # --input-size
    ("run {image} --input-size 240", "size '240' is not HxW, e.g. 240x320", 2),
    ("run {image} --input-size 0x320", "size '0x320': height and width must be positive", 2),
    # --intrinsics
    ("run {image} --intrinsics 0,0,0,0", "--intrinsics 0,0,0,0: fx and fy must be positive", 2),
    ("run {image} --intrinsics nan,259,160,120", "--intrinsics nan,259,160,120: fx and fy must be positive", 2),
    ("run {image} --intrinsics inf,259,160,120", "all four numbers finite", 2),
    ("run {image} --intrinsics -259,259,160,120", "--intrinsics -259,259,160,120: fx and fy must be positive", 2),
    ("run {image} --intrinsics 259,259,160,120 --hfov 60", "give --intrinsics or --hfov, not both", 2),
    ("data import cad60 {tmp} --out {tmp}/imported --intrinsics 0,0,0,0", "fx and fy must be positive", 2),
    # devices, export
    pytest.param("run {image} --device cuda", "--device cuda: no CUDA GPU is visible here", 2,
                 marks=pytest.mark.skipif(not NO_GPU, reason="a GPU is visible")),
    ("run {image} --device nonsense", "--device nonsense: not a device", 2),
    ("export --ckpt {weights} --format onnx --size 10x10 --out {tmp}/small.onnx", "at least 32x32 pixels", 2),
    ("export --ckpt {weights} --format onnx --out {tmp}/m.xml", "onnx exports are .onnx files", 2),
    ("export --ckpt {weights} --format onnx --precision int8 --calib {truncated} --out {tmp}/q.onnx",
     "no readable calibration frames", 2),
    # broken or unfinished datasets
    ("data check {broken_json}", "dataset.json: not valid JSON", 2),
    ("train --data {broken_json} --out {tmp}/run-json --workers 0", "dataset.json: not valid JSON", 2),
    ("data check {meta_only}", "index.jsonl: missing; the dataset is unfinished: rerun the `hdes data synth`", 2),
    ("train --data {mixed} --out {tmp}/run-mixed --batch-size 2 --workers 0 --max-steps 1",
     "frames of 2 sizes (64x40, 64x48) cannot be batched at native size; pass --resize HxW", 2),
    # a model that is neither a file nor shipped weights
    ("run {image} --model hdesnet-60x80", "hdesnet-60x80: no such model file; give a checkpoint, .safetensors, "
     ".onnx, .xml or .engine file, or shipped weights: hdesnet-120x160, hdesnet-240x320", 2),
    # a distance source that does not exist
    ("run {image} --out {tmp}/run-fuse --fuse network,lidar",
     "--fuse network,lidar: give network and any of ground_plane, height_prior, floor_scale, comma separated", 2),
    # weights whose stored fusion calibration is damaged
    ("run {image} --out {tmp}/run-fusion --model {bad_fusion}",
     "bad_fusion.safetensors: fusion calibration {'rel_sigma': {'network': -1.0}}: needs a positive rel_sigma", 2),
    # outputs that cannot be written: refused before any work
    ("run {image} --out /proc/hdes-out", "--out /proc/hdes-out: cannot write there", 2),
    ("run {image} --out {image}/out", "image.png is a file, not a folder", 2),
    ("run {image} --out {tmp}/run-bag --bag /proc/hdes.mcap", "--bag /proc/hdes.mcap: cannot write there", 2),
    ("run {image} --out {tmp}/run-rrd --rerun {image}", "already exists; give a new path (recordings are never", 2),
    ("export --ckpt {weights} --format onnx --out /proc/hdes.onnx", "--out /proc/hdes.onnx: cannot write there", 2),
    ("serve --port 99999", "--port 99999: not a port number (0-65535)", 2),
    ("data show {good} --out /proc/hdes-sheet.png", "--out /proc/hdes-sheet.png: cannot write there", 2),
    ("data synth --out {image} --frames 1", "image.png: is a file; give a folder (created if missing)", 2),
    ("demo --out {image}", "image.png: is a file; give a folder (created if missing)", 2),
    # a checkpoint of another model: a short line
    ("train --data {good} --out {tmp}/run-init --init {weights} --num-classes 3 --batch-size 2 --workers 0",
     "weights do not fit hdesnet(num_classes=3): num_classes=None there vs 3 here", 2),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad")
    good = write_tiny_dataset(tmp / "good")

    def with_depth(name, scale):
        """The tiny dataset with its depth PNGs in another unit (metres -> value * scale)."""
        root = write_tiny_dataset(tmp / name)
        for record in read_index(root):
            path = frame_paths(root, record.frame)["depth"]
            write_png(path, np.rint(read_depth_m(path).astype(np.float64) * scale).astype(np.uint16))
        return root

    broken_json = write_tiny_dataset(tmp / "broken_json")
    write_text(broken_json / "dataset.json", '{"format": "hdes-rgbd/1", "name": ')
    meta_only = tmp / "meta_only"
    write_text(meta_only / "dataset.json", (good / "dataset.json").read_text())
    mixed, small = write_tiny_dataset(tmp / "mixed"), write_tiny_dataset(tmp / "small", size=(40, 64))
    for frame in ("000000", "000002"):  # one smaller frame in each sequence, so in each split
        for kind, path in frame_paths(small, frame).items():
            frame_paths(mixed, frame)[kind].write_bytes(path.read_bytes())
    finalize(mixed)
    truncated = tmp / "truncated"
    truncated.mkdir()
    png = (good / "rgb" / "000000.png").read_bytes()
    (truncated / "frame.png").write_bytes(png[: len(png) // 2])
    image = tmp / "image.png"
    image.write_bytes(png)
    video = tmp / "video.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    for frame in np.random.default_rng(0).integers(0, 255, (10, 48, 64, 3), dtype=np.uint8):
        writer.write(frame)
    writer.release()
    truncated_video = tmp / "truncated.mp4"  # the first half: no index ('moov atom'), FFmpeg cannot open it
    truncated_video.write_bytes(video.read_bytes()[: video.stat().st_size // 2])
    bad_fusion = tmp / "bad_fusion.safetensors"
    save_weights(bad_fusion, {**load_checkpoint(default_model_path()), "fusion": {"rel_sigma": {"network": -1.0}}})
    return {"tmp": tmp, "good": good, "metres": with_depth("metres", 1.0), "tenth_mm": with_depth("tenth_mm", 1e4),
            "broken_json": broken_json, "meta_only": meta_only, "mixed": mixed, "truncated": truncated, "image": image,
            "truncated_video": truncated_video,
            "weights": default_model_path(), "bad_fusion": bad_fusion}


@pytest.mark.parametrize("argv, fragment, code", CLI_CASES)
def test_cli_bad_input_is_one_clear_line(files, capsys, argv, fragment, code):
    assert main(shlex.split(argv.format(**files))) == code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("hdes ") and fragment in last, last
    assert len(last) < 400


def test_an_unreadable_video_gets_hdes_line_alone(files, capfd):
    """FFmpeg's own complaint (written by the decoder, below Python) is silenced: one line is left."""
    assert main(["run", str(files["truncated_video"]), "--out", str(files["tmp"] / "run-video")]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert err == [f"hdes run: error: {files['truncated_video']}: could not be opened; is it a video OpenCV "
                   "can decode?"]
    assert not (files["tmp"] / "run-video").exists()


def test_data_check_accepts_the_declared_range(files, capsys):
    assert main(["data", "check", str(files["good"])]) == 0
    assert "depth        2.000 - 4.000 m" in capsys.readouterr().out


@pytest.fixture(scope="module")
def api():
    return Predictor()


FRAME = np.random.default_rng(0).integers(0, 256, (48, 64, 3), dtype=np.uint8)

API_CASES = [
    (lambda api: api.predict(np.zeros((0, 0, 3), np.uint8)), ValueError, "empty frame: shape (0, 0, 3) has no pixels"),
    (lambda api: api.predict(FRAME[..., 0]), ValueError, "got shape (48, 64)"),
    (lambda api: api.predict(FRAME.astype(np.float32) / 255), ValueError, "expected uint8 (or uint16) RGB frames"),
    (lambda api: api.predict([FRAME, FRAME[:40]]), ValueError, "frames of different shapes in one batch"),
    (lambda api: Intrinsics(0.0, 0.0, 0.0, 0.0), ValueError, "fx and fy must be positive"),
    (lambda api: Intrinsics(float("nan"), 1.0, 1.0, 1.0), ValueError, "all four finite"),
]


@pytest.mark.parametrize("call, error, fragment", API_CASES)
def test_api_bad_input_is_one_clear_error(api, call, error, fragment):
    with pytest.raises(error) as raised:
        call(api)
    assert fragment in str(raised.value) and "\n" not in str(raised.value)


def test_api_takes_views_read_only_and_uint16_frames(api):
    reference = api.predict(FRAME)
    bgr = np.ascontiguousarray(FRAME[..., ::-1])
    read_only = FRAME.copy()
    read_only.setflags(write=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "NumPy array is not writable" warning
        flipped = api.predict(bgr[..., ::-1])  # the usual BGR -> RGB idiom: negative strides
        frozen = api.predict(read_only)
    wide = api.predict(FRAME.astype(np.uint16) * 256)  # a 16-bit frame whose 8-bit version is FRAME
    for result in (flipped, frozen, wide):
        np.testing.assert_array_equal(result.depth_m, reference.depth_m)
    assert as_batch(FRAME).flags.writeable


def test_stale_checkpoint_temp_files_are_removed(tmp_path):
    from hdes.engine.checkpoint import save_checkpoint

    stale = tmp_path / ".last.pt.abc123.tmp"  # what kill -9 during a save leaves
    stale.write_bytes(b"partial")
    save_checkpoint(tmp_path / "last.pt", {"model": {}})
    assert (tmp_path / "last.pt").is_file() and not stale.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


def test_ctrl_c_on_train_names_resume(monkeypatch, tmp_path, capsys):
    import hdes.engine.trainer

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(hdes.engine.trainer, "train", interrupted)
    assert main(["train", "--data", str(tmp_path), "--out", str(tmp_path / "run")]) == 130
    assert f"continue with `hdes train --resume {tmp_path / 'run'}`" in capsys.readouterr().err


def test_body_model_prints_no_warp_cuda_warning():
    done = subprocess.run([sys.executable, "-c", "from hdes.data.synth.bodies import BodyModel; BodyModel()"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "Warp CUDA warning" not in done.stderr


def test_serve_on_a_port_in_use_is_one_line(capsys):
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port)]) == 2
    assert capsys.readouterr().err.strip() == (f"hdes serve: error: --host 127.0.0.1 --port {port}: cannot listen "
                                               "there (Address already in use); choose another --port (or --host)")
