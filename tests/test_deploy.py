"""Export and the Predictor: every backend on this machine against PyTorch on the same frames."""

import numpy as np
import pytest
import torch

from hdes.cli import main
from hdes.deploy.backends import BackendUnavailable, model_info, open_backend
from hdes.deploy.export import export
from hdes.deploy.predictor import SHIPPED_WEIGHTS, Predictor, shipped_weights_path
from hdes.metrics import prediction_agreement
from hdes.models import build

SIZE = (96, 128)


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    net = build("hdesnet", width_mult=0.5)
    net.train()
    with torch.no_grad():  # give BatchNorm realistic running statistics
        for _ in range(5):
            net(torch.rand(4, 3, *SIZE))
    return net.eval()


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(0)
    base = (rng.random((2, 120, 160, 3)) * 255).astype(np.uint8)
    base[:, 40:100, 60:90] = 200  # a bright block
    return base


@pytest.fixture(scope="module")
def exported(model, tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    info = model_info(model, "hdesnet", {"width_mult": 0.5}, SIZE)
    return {
        "onnx": export(model, info, "onnx", out / "m.onnx"),
        "openvino": export(model, info, "openvino", out / "m.xml"),
        "dynamic": export(model, model_info(model, "hdesnet", {"width_mult": 0.5}, None), "onnx", out / "d.onnx"),
    }


def test_onnx_has_named_io_opset_and_metadata(exported):
    import onnx

    proto = onnx.load(str(exported["onnx"]))
    assert [i.name for i in proto.graph.input] == ["image"]
    assert [o.name for o in proto.graph.output] == ["depth", "seg"]
    assert max(o.version for o in proto.opset_import if o.domain in ("", "ai.onnx")) >= 17
    meta = {p.key: p.value for p in proto.metadata_props}
    assert meta["model"] == "hdesnet" and meta["input_size"] == "96x128" and "max_depth_m" in meta
    assert "rgb / 255" in meta["normalisation"]


@pytest.mark.parametrize("backend, key", [("onnxruntime", "onnx"), ("openvino", "openvino")])
def test_fp32_parity_with_torch(model, frames, exported, backend, key):
    reference = Predictor(model, input_hw=SIZE).predict(list(frames), full_resolution=True)  # the export's size
    results = Predictor(exported[key], backend=backend).predict(list(frames), full_resolution=True)
    for ref, out in zip(reference, results):
        assert out.depth_m.shape == (120, 160) and out.person_mask.dtype == bool
        assert np.abs(ref.depth_m - out.depth_m).max() < 1e-3
        assert np.abs(ref.person_prob - out.person_prob).max() < 1e-3


def test_dynamic_onnx_takes_any_size_and_batch(model, exported):
    backend = open_backend(exported["dynamic"], "onnxruntime")
    for shape in [(1, 3, 64, 96), (3, 3, 120, 160)]:
        x = np.random.default_rng(1).random(shape, dtype=np.float32)
        depth, seg = backend.run(x)
        with torch.no_grad():
            ref = model(torch.from_numpy(x))
        assert depth.shape == tuple(ref["depth"].shape)
        assert np.abs(depth - ref["depth"].numpy()).max() < 1e-3


def test_single_frame_and_batch_api(model, frames):
    predictor = Predictor(model)
    one = predictor.predict(frames[0], full_resolution=True)
    many = predictor.predict(frames, full_resolution=True)
    assert one.depth_m.shape == (120, 160) and len(many) == 2
    assert np.allclose(one.depth_m, many[0].depth_m, atol=1e-5)
    with pytest.raises(ValueError, match="uint8"):
        predictor.predict(frames[0].astype(np.float32))


def test_flip_average_answers_a_mirrored_frame_with_the_mirrored_prediction(model, frames, exported):
    """The network alone is not mirror-symmetric (strided convolutions sample from the left edge);
    averaged with its mirror image, every backend's prediction is."""
    mirror = np.ascontiguousarray(frames[0][:, ::-1])
    plain = Predictor(model)
    assert np.abs(plain.predict(frames[0]).depth_m - plain.predict(mirror).depth_m[:, ::-1]).max() > 1e-3
    for source in (model, exported["onnx"], exported["openvino"]):
        predictor = Predictor(source, flip_average=True)
        a, b = predictor.predict(frames[0]), predictor.predict(mirror)
        assert np.allclose(a.depth_m, b.depth_m[:, ::-1], rtol=1e-4, atol=1e-5)
        assert np.allclose(a.person_prob, b.person_prob[:, ::-1], atol=1e-5)


def test_missing_backend_package_is_one_line(monkeypatch, exported):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name == "onnxruntime":
            raise ImportError("no")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(BackendUnavailable, match="pip install onnxruntime"):
        open_backend(exported["onnx"], "onnxruntime")
    if not torch.cuda.is_available():
        with pytest.raises(BackendUnavailable):
            open_backend(exported["onnx"], "tensorrt")


def test_export_cli_errors(tmp_path, capsys):
    assert main(["export", "--ckpt", str(tmp_path / "none.pt"), "--format", "onnx", "--out",
                 str(tmp_path / "m.onnx")]) == 2
    assert "no such checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("name, backend", [("m.onnx", "onnxruntime"), ("m.xml", "openvino"), ("m.engine", "tensorrt"),
                                           ("best.pt", "torch"), ("w.safetensors", "torch"), ("runs/x", "torch")])
def test_backend_is_picked_from_the_file_suffix(name, backend):
    from hdes.deploy.backends import backend_for

    assert backend_for(name) == backend


def test_predictor_opens_exports_by_their_suffix(exported, frames):
    for key, backend in (("onnx", "onnxruntime"), ("openvino", "openvino")):
        predictor = Predictor(exported[key])  # the README's hdes.Predictor("model.onnx")
        assert predictor.backend.name == backend and predictor.input_hw == SIZE
        assert np.isfinite(predictor.predict(frames[0]).depth_m).all()


@pytest.fixture(scope="module")
def calibrated_export(tmp_path_factory):
    """The shipped weights with a fusion calibration written into them, and `hdes export` of them to ONNX
    at 64x80: (weights, the fusion Perception used before, calibration dict, the export, what it printed)."""
    import contextlib
    import io

    from hdes.deploy.predictor import default_model_path
    from hdes.engine.checkpoint import load_checkpoint, save_weights, write_fusion_calibration
    from hdes.perception.geometry import FusionCalibration
    from hdes.perception.perceive import Perception

    root = tmp_path_factory.mktemp("calibrated")
    weights = root / "w.safetensors"
    save_weights(weights, {**load_checkpoint(default_model_path()), "fusion": None})
    uncalibrated = Perception(Predictor(weights)).fusion
    calibration = FusionCalibration({"network": 0.09, "ground_plane": 0.06, "height_prior": 0.15},
                                    {"network": 0.02, "ground_plane": 0.06}, "a test").to_dict()
    write_fusion_calibration(weights, calibration)
    out = root / "export" / "w.onnx"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["export", "--ckpt", str(weights), "--format", "onnx", "--size", "64x80", "--out", str(out)]) == 0
    return weights, uncalibrated, calibration, out, printed.getvalue()


def test_export_cli_writes_a_model_that_matches_torch(calibrated_export, frames):
    weights, _, _, out, printed = calibrated_export
    assert f"{out}: onnx fp32" in printed
    assert [p.name for p in out.parent.iterdir()] == ["w.onnx"]  # no temp files left behind
    exported = Predictor(out).predict(frames[0])
    reference = Predictor(weights, input_hw=(64, 80)).predict(frames[0])
    assert exported.depth_m.shape == reference.depth_m.shape
    assert np.median(np.abs(exported.depth_m - reference.depth_m)) < 0.01


def test_a_fusion_calibration_travels_with_the_weights_into_exports(calibrated_export):
    from safetensors import safe_open

    from hdes.engine.checkpoint import write_fusion_calibration
    from hdes.perception.geometry import DEFAULT_FUSION, FusionCalibration
    from hdes.perception.perceive import Perception

    weights, uncalibrated, calibration, out, _ = calibrated_export
    assert uncalibrated == DEFAULT_FUSION  # weights saved without a calibration: the default
    with safe_open(str(weights), framework="pt") as f:
        assert f.get_tensor(next(iter(f.keys()))).dtype == torch.float16  # the tensors stay as stored
    assert Predictor(weights).info.fusion == calibration
    assert Perception(Predictor(weights)).fusion == FusionCalibration.from_dict(calibration)
    assert Predictor(out).info.fusion == calibration
    with pytest.raises(Exception, match="stored in .safetensors weights"):
        write_fusion_calibration(out, calibration)


def test_int8_export_keeps_every_metadata_key_and_the_stem_fp32(exported, frames, tmp_path):
    import onnx
    from PIL import Image

    from hdes.deploy.backends import read_onnx_info
    from hdes.deploy.export import FP32_STEM_CONVS, calibration_frames, quantize_int8

    for i, frame in enumerate(frames):
        Image.fromarray(frame).save(tmp_path / f"{i}.png")
    reader = calibration_frames(tmp_path, read_onnx_info(exported["onnx"]), 64)
    int8 = quantize_int8(exported["onnx"], tmp_path / "q.onnx", reader)  # export's INT8 step
    meta = {key: {p.key: p.value for p in onnx.load(str(path)).metadata_props} for key, path in
            (("fp32", exported["onnx"]), ("int8", int8))}
    assert set(meta["int8"]) == set(meta["fp32"]) and meta["int8"]["precision"] == "int8"
    assert Predictor(int8).info.precision == "int8"
    graph = onnx.load(str(int8)).graph
    dequantized = {output for node in graph.node if node.op_type == "DequantizeLinear" for output in node.output}
    quantized_inputs = [any(name in dequantized for name in node.input)
                        for node in graph.node if node.op_type == "Conv"]
    assert quantized_inputs[:FP32_STEM_CONVS] == [False] * FP32_STEM_CONVS and all(quantized_inputs[FP32_STEM_CONVS:])


@pytest.fixture(scope="module")
def shipped_frames(tmp_path_factory):
    """Synthetic CAD-60-like frames (the shipped model's domain) and a calibration set."""
    from hdes.data.format import frame_paths, read_index, read_rgb
    from hdes.data.synth.generator import SynthConfig, generate

    root = tmp_path_factory.mktemp("shipped")
    generate(SynthConfig(frames=24, seed=4242, sequence_length=6), root / "data", progress=False)
    frames = [read_rgb(frame_paths(root / "data", r.frame)["rgb"]) for r in read_index(root / "data")]
    return root, frames


# Thresholds measured on the shipped weights over these 24 frames (docs/BENCHMARKS.md, "Parity"):
# bf16 keeps an 8-bit mantissa, so depth agreement stays near 1 and masks flip only on their edges;
# INT8 (QDQ, per-channel 7-bit weights, MinMax calibration on 24 frames) moves more pixels. The
# bounds leave margin below the measured values so that another CPU's rounding does not fail them;
# the INT8 depth bound catches int16 saturation (stage 26 with 8-bit weights on AVX2: 98.3 %).
REDUCED_PRECISION_BOUNDS = {"openvino-bf16": (0.998, 0.995), "onnxruntime-int8": (0.995, 0.99),
                            "openvino-int8": (0.995, 0.99)}


@pytest.fixture(scope="module", params=list(SHIPPED_WEIGHTS))
def shipped_onnx(shipped_frames, request):
    """Each shipped weights file exported once to fp32 ONNX at its training size, as `hdes export` does,
    for every reduced precision: (its name, the .onnx)."""
    from hdes.deploy.export import export_checkpoint

    return request.param, export_checkpoint(shipped_weights_path(request.param), "onnx",
                                            shipped_frames[0] / f"{request.param}.onnx")


@pytest.mark.parametrize("spec", list(REDUCED_PRECISION_BOUNDS))
def test_reduced_precision_agreement_on_the_shipped_models(shipped_frames, shipped_onnx, spec):
    """The steps of `export` from its fp32 ONNX on: INT8 quantisation, then OpenVINO conversion."""
    from hdes.deploy.backends import read_onnx_info
    from hdes.deploy.export import calibration_frames, export_openvino, quantize_int8

    root, frames = shipped_frames
    backend, precision = spec.split("-")
    name, onnx = shipped_onnx
    if precision == "int8":
        onnx = quantize_int8(onnx, root / f"{name}-{spec}.onnx",
                             calibration_frames(root / "data", read_onnx_info(onnx), 64))
    path = onnx if backend == "onnxruntime" else export_openvino(onnx, root / f"{name}-{spec}.xml", precision)
    reference = Predictor(name).predict(frames)
    depth_agreement, mask_agreement = prediction_agreement(reference, Predictor(path, backend=backend).predict(frames))
    min_depth, min_mask = REDUCED_PRECISION_BOUNDS[spec]
    assert depth_agreement >= min_depth and mask_agreement >= min_mask, (depth_agreement, mask_agreement)


def test_bench_speed_runs_and_writes_tables(tmp_path, capsys):
    import json

    assert main(["bench", "speed", "--models", "hdesnet,fastdepth", "--backends", "torch,onnxruntime",
                 "--sizes", "64x64", "--rounds", "1", "--block-s", "0.01", "--json", str(tmp_path / "s.json"),
                 "--markdown", str(tmp_path / "s.md")]) == 0
    report = json.loads((tmp_path / "s.json").read_text())
    assert report["machine"]["threads"] == 2 and len(report["results"]) == 4
    assert all(r["fps"] > 0 and r["p90_ms"] >= r["median_ms"] for r in report["results"])
    text = (tmp_path / "s.md").read_text()
    assert "HDES-Net FPS / FastDepth FPS" in text and "Table 7: baselines" in text
    assert main(["bench", "speed", "--models", "nope"]) == 2
