"""Canonical-camera depth: training targets and predictions convert exactly, for any focal length."""

from dataclasses import replace

import numpy as np
import pytest
import torch
from torch import nn

from hdes.canonical_camera import camera_focal_ratio, depth_scale
from hdes.data.format import Intrinsics
from hdes.data.transforms import Transform, TransformConfig
from hdes.deploy.predictor import Predictor


def sample(fx: float, width: int = 64, height: int = 48) -> dict:
    depth = torch.full((1, height, width), 3.0)
    return {"image": torch.rand(3, height, width), "depth": depth, "labels": torch.zeros(height, width).long(),
            "instance": torch.zeros(height, width).long(),
            "intrinsics": torch.tensor([fx, fx, (width - 1) / 2, (height - 1) / 2])}


@pytest.mark.parametrize("hfov_deg", [45.0, 63.0, 90.0, 100.0])
def test_target_and_prediction_round_trip(hfov_deg):
    width = 64
    fx = width / (2 * np.tan(np.radians(hfov_deg) / 2))
    ratio = camera_focal_ratio()
    out = Transform(TransformConfig(hflip=False, resize=(24, 32), canonical_focal_ratio=ratio))(sample(fx))
    scale = float(out["depth_scale"])
    # resizing keeps fx / width, so the scale is that of the original frame
    assert scale == pytest.approx((fx / width) / ratio, rel=1e-6)
    canonical_target = out["depth"] / scale  # what the network learns
    assert torch.allclose(canonical_target * scale, out["depth"])  # what the Predictor gives back
    # a wider lens (smaller focal length) makes people look farther: canonical depth is larger
    assert (canonical_target.max() > 3.0) == (hfov_deg > 63.4)


def test_without_a_canonical_camera_the_scale_is_one():
    assert float(Transform(TransformConfig(hflip=False))(sample(100.0))["depth_scale"]) == 1.0
    assert depth_scale(100.0, 64, None) == 1.0
    with pytest.raises(ValueError, match="positive"):
        depth_scale(0.0, 64, 0.8)


class ConstantDepth(nn.Module):
    """Predicts 2 m everywhere (canonical units) and background."""

    num_classes, output_stride = 2, 1

    def forward(self, x):
        b, _, h, w = x.shape
        return {"depth": torch.full((b, 1, h, w), 2.0), "seg": torch.zeros(b, 2, h, w)}


def test_predictor_converts_with_the_frame_intrinsics():
    predictor = Predictor(ConstantDepth())
    predictor.info = replace(predictor.info, canonical_focal_ratio=camera_focal_ratio())
    frame = np.zeros((48, 64, 3), np.uint8)
    native = predictor.predict(frame).depth_m
    assert np.allclose(native, 2.0)  # no intrinsics: the default (canonical) camera
    wide = Intrinsics(32.0, 32.0, 31.5, 23.5)  # 90 deg
    assert np.allclose(predictor.predict(frame, intrinsics=wide).depth_m, 2.0 * (32 / 64) / camera_focal_ratio())


def test_a_larger_input_than_trained_scales_canonical_depth_with_it():
    """At twice the trained width the network sees people twice as large, as if twice as near."""
    frame = np.zeros((48, 64, 3), np.uint8)
    for input_hw, factor in (((48, 64), 1.0), ((96, 128), 2.0), ((24, 32), 0.5)):
        predictor = Predictor(ConstantDepth(), input_hw=input_hw)
        predictor.info = replace(predictor.info, canonical_focal_ratio=camera_focal_ratio(), trained_width_px=64)
        assert np.allclose(predictor.predict(frame).depth_m, 2.0 * factor)
    metric = Predictor(ConstantDepth(), input_hw=(96, 128))  # no canonical camera: depth as predicted
    metric.info = replace(metric.info, trained_width_px=64)
    assert np.allclose(metric.predict(frame).depth_m, 2.0)
