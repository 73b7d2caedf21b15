import math

import numpy as np
import pytest
import torch

from hdes.metrics import ConfusionMatrix, DepthMeter, Evaluator, depth_errors, paired_median_difference


def test_depth_errors_hand_computed():
    pred = torch.tensor([1.0, 2.0, 4.0])
    gt = torch.tensor([1.0, 1.0, 5.0])
    e = depth_errors(pred, gt)
    assert e["mse"].item() == pytest.approx((0 + 1 + 1) / 3)
    assert e["mae"].item() == pytest.approx(2 / 3)
    assert e["absrel"].item() == pytest.approx((0 + 1 + 0.2) / 3)
    # ratios 1, 2 and 1.25: thresholds 1.25, 1.5625, 1.953
    assert e["delta1"].item() == pytest.approx(1 / 3)
    assert e["delta2"].item() == pytest.approx(2 / 3)  # 1 and 1.25 < 1.5625
    assert e["delta3"].item() == pytest.approx(2 / 3)  # 2 > 1.953
    assert depth_errors(torch.tensor([0.0]), torch.tensor([2.0]))["delta3"].item() == 0.0


def test_meter_skips_invalid_pixels_and_empty_images():
    gt = torch.zeros(3, 1, 2, 2)
    pred = torch.full((3, 1, 2, 2), 2.0)
    gt[0, 0, 0, 0] = 1.0  # image 0: one valid pixel, error 1 m
    gt[1] = 2.0  # image 1: perfect, 4 valid pixels
    pred[1, 0, 0, 0] = 2.0
    # image 2: no valid pixel -> skipped, never NaN
    meter = DepthMeter()
    meter.update(pred, gt)
    out = meter.compute()
    assert meter.images == 2
    # per-image MSE 1 and 0 -> dataset RMSE sqrt(0.5), not the pixel-pooled sqrt(1/5)
    assert out["rmse"] == pytest.approx(math.sqrt(0.5))
    assert out["mae"] == pytest.approx(0.5)
    assert out["delta1"] == pytest.approx(0.5)
    assert all(v is not None and not math.isnan(v) for v in out.values())


def test_meter_with_no_valid_image_reports_none():
    meter = DepthMeter()
    meter.update(torch.ones(1, 1, 4, 4), torch.zeros(1, 1, 4, 4))
    assert meter.images == 0 and meter.compute()["rmse"] is None


def test_confusion_matrix_iou_cases():
    target = torch.tensor([[0, 1], [1, 255]])
    perfect = ConfusionMatrix(2)
    perfect.update(torch.tensor([[0, 1], [1, 0]]), target)  # the ignored pixel's prediction does not count
    assert perfect.compute()["people_iou"] == 1.0 and perfect.compute()["miou"] == 1.0

    missed = ConfusionMatrix(2)
    missed.update(torch.zeros(2, 2, dtype=torch.long), target)
    assert missed.compute()["people_iou"] == 0.0
    assert missed.compute()["miou"] == pytest.approx((1 / 3 + 0) / 2)

    half = ConfusionMatrix(2)
    half.update(torch.tensor([[1, 1], [0, 0]]), target)  # TP 1, FP 1, FN 1
    assert half.compute()["people_iou"] == pytest.approx(1 / 3)


def test_confusion_accumulates_over_the_dataset():
    """IoU over the whole set, not a mean of per-image IoUs."""
    cm = ConfusionMatrix(2)
    cm.update(torch.tensor([1, 1, 1, 1]), torch.tensor([1, 1, 1, 1]))  # image IoU 1
    cm.update(torch.tensor([0]), torch.tensor([1]))  # image IoU 0
    assert cm.compute()["people_iou"] == pytest.approx(4 / 5)


def test_confusion_rejects_out_of_range_labels():
    with pytest.raises(ValueError, match="label outside"):
        ConfusionMatrix(2).update(torch.tensor([0]), torch.tensor([3]))


def test_evaluator_upsamples_clamps_and_scores_person_pixels():
    gt_depth = torch.full((1, 1, 4, 4), 2.0)
    gt_depth[..., 0, 0] = 0.0
    labels = torch.zeros(1, 4, 4, dtype=torch.long)
    labels[..., 2:, :] = 1
    # half-resolution prediction, constant 12 m -> clamped to the 10 m maximum
    seg = torch.zeros(1, 2, 2, 2)
    seg[:, 0, 0, :] = 5.0  # top half background, bottom half person, after bilinear upsampling
    seg[:, 1, 1, :] = 5.0
    outputs = {"depth": torch.full((1, 1, 2, 2), 12.0), "seg": seg}
    evaluator = Evaluator(max_depth_m=10.0)
    evaluator.update(outputs, gt_depth, labels)
    out = evaluator.compute()
    assert out["rmse"] == pytest.approx(8.0)
    assert out["person_rmse"] == pytest.approx(8.0)
    assert out["delta3"] == 0.0
    assert out["people_iou"] == 1.0
    assert out["images"] == 1


def test_perfect_prediction():
    gt_depth = torch.rand(2, 1, 8, 8) * 5 + 0.5
    labels = (torch.rand(2, 8, 8) > 0.5).long()
    seg = torch.nn.functional.one_hot(labels, 2).permute(0, 3, 1, 2).float()
    evaluator = Evaluator()
    evaluator.update({"depth": gt_depth.clone(), "seg": seg}, gt_depth, labels)
    out = evaluator.compute()
    assert out["rmse"] == pytest.approx(0.0, abs=1e-6)
    assert out["delta1"] == 1.0 and out["people_iou"] == 1.0 and out["miou"] == 1.0


@pytest.mark.parametrize("shift, interval_holds_zero", [(0.0, True), (0.01, False), (-0.01, False)])
def test_paired_median_difference(shift, interval_holds_zero):
    b = np.random.default_rng(1).uniform(0.0, 0.2, 400)
    difference, low, high = paired_median_difference(b + shift, b)
    assert difference == pytest.approx(shift) and low <= difference <= high
    assert (low <= 0 <= high) == interval_holds_zero


def test_paired_median_difference_needs_pairs():
    with pytest.raises(ValueError, match="two equal, non-empty 1-D arrays"):
        paired_median_difference([0.1, 0.2], [0.1])


def test_a_cluster_bootstrap_widens_the_interval_of_correlated_samples():
    rng = np.random.default_rng(2)
    scene_a, scene_b = rng.uniform(0.0, 0.2, 20), rng.uniform(0.0, 0.2, 20)
    a, b = np.repeat(scene_a, 20), np.repeat(scene_b, 20)  # 20 scenes of 20 frames that agree within each
    _, low, high = paired_median_difference(a, b)
    _, group_low, group_high = paired_median_difference(a, b, groups=np.repeat(np.arange(20), 20), resamples=500)
    assert group_high - group_low > 2 * (high - low)
