import pytest
import torch

from hdes.losses import (LossConfig, depth_loss, person_distance_loss, seg_loss, silog_loss, soft_person_iou_loss,
                         total_loss)
from hdes.resample import resize_depth, resize_labels


def test_depth_resize_never_mixes_invalid_pixels():
    depth = torch.tensor([[[[2.0, 0.0], [0.0, 0.0]]]])  # one valid pixel in the 2x2 cell
    assert resize_depth(depth, (1, 1)).item() == 2.0  # not 0.5
    assert resize_depth(torch.zeros(1, 1, 2, 2), (1, 1)).item() == 0.0  # stays invalid
    assert resize_depth(depth, (4, 4)).shape == (1, 1, 4, 4)
    assert set(resize_depth(depth, (4, 4)).unique().tolist()) == {0.0, 2.0}


def test_depth_loss_ignores_invalid_pixels():
    target = torch.zeros(1, 1, 4, 4)
    target[..., :2, :] = 3.0
    pred = torch.full((1, 1, 4, 4), 3.0)
    pred[..., 2:, :] = 100.0  # wrong only where the target is invalid
    assert depth_loss(pred, target).item() == 0.0
    assert depth_loss(torch.full((1, 1, 4, 4), 1.0), target).item() == torch.tensor(1.5).item()  # |2|-0.5


def test_depth_loss_all_invalid_is_zero_with_gradient():
    pred = torch.ones(1, 1, 4, 4, requires_grad=True)
    loss = depth_loss(pred, torch.zeros(1, 1, 8, 8))
    loss.backward()
    assert loss.item() == 0.0 and pred.grad is not None


def test_seg_loss_ignore_index_and_resizing():
    logits = torch.zeros(1, 2, 2, 2)
    logits[:, 1] = 10.0
    labels = torch.full((1, 4, 4), 255)
    labels[0, 0, 0] = 1
    assert seg_loss(logits, labels).item() < 1e-3  # only the one person pixel counts
    assert resize_labels(labels, (2, 2)).dtype == labels.dtype


def test_total_loss_weights():
    outputs = {"depth": torch.full((1, 1, 4, 4), 1.0), "seg": torch.zeros(1, 2, 4, 4)}
    depth = torch.full((1, 1, 4, 4), 3.0)
    labels = torch.zeros(1, 4, 4, dtype=torch.long)
    both = total_loss(outputs, depth, labels)
    depth_only = total_loss(outputs, depth, labels, LossConfig(seg_weight=0.0))
    assert torch.isclose(both["loss"], both["depth"] + both["seg"])
    assert torch.isclose(depth_only["loss"], both["depth"])


def test_person_depth_weight_counts_person_pixels_more():
    # 4 of 16 pixels off by 2 m (smooth L1 1.5), one of them a person pixel that counts 1 + 3 times
    outputs = {"depth": torch.full((1, 1, 4, 4), 3.0), "seg": torch.zeros(1, 2, 4, 4)}
    depth = torch.full((1, 1, 4, 4), 3.0)
    depth[0, 0, 0, :] = 1.0
    labels = torch.zeros(1, 4, 4, dtype=torch.long)
    labels[0, 0, 0] = 1
    plain = total_loss(outputs, depth, labels)["depth"]
    weighted = total_loss(outputs, depth, labels, LossConfig(person_depth_weight=3.0))["depth"]
    assert torch.isclose(plain, torch.tensor(4 * 1.5 / 16))
    assert torch.isclose(weighted, torch.tensor((4 * 1.5 + 1.5 * 3) / (16 + 3)))


def test_silog_is_zero_for_exact_depth_and_scale_invariant_at_lambda_one():
    target = torch.rand(2, 1, 8, 8) * 4 + 0.5
    assert silog_loss(target.clone(), target).item() < 1e-5
    pred = target * torch.exp(torch.randn_like(target) * 0.1)
    assert silog_loss(2.0 * pred, target, lam=1.0).item() == pytest.approx(silog_loss(pred, target, lam=1.0).item(),
                                                                          rel=1e-4)
    # with lambda 0.5 a global scale error still costs something
    assert silog_loss(2.0 * target, target, lam=0.5).item() > 0.4


@pytest.mark.parametrize("name", ["paper", "silog"])
def test_depth_loss_options_and_person_weighting(name):
    depth = torch.full((1, 1, 8, 8), 2.0)
    labels = torch.zeros(1, 8, 8).long()
    labels[:, :4] = 1
    pred = depth.clone()
    pred[..., :4, :] = 3.0  # wrong on the person only
    outputs = {"depth": pred, "seg": torch.zeros(1, 2, 8, 8)}
    plain = total_loss(outputs, depth, labels, LossConfig(depth_loss=name))["depth"]
    weighted = total_loss(outputs, depth, labels, LossConfig(depth_loss=name, person_depth_weight=4.0))["depth"]
    assert plain > 0 and weighted > plain
    with pytest.raises(ValueError, match="choose paper or silog"):
        total_loss(outputs, depth, labels, LossConfig(depth_loss="l2"))


def test_person_distance_loss_counts_each_person_once():
    # image 0: person 1 (12 px) 2x too far, person 2 (1 px) exact; image 1: person 1 (4 px) exact;
    # background and unknown (255) pixels are wrong but never count
    target = torch.full((2, 1, 4, 4), 2.0)
    instance = torch.zeros(2, 4, 4, dtype=torch.long)
    instance[0, :3] = 1
    instance[0, 3, 0] = 2
    instance[0, 3, 1] = 255
    instance[1, :1] = 1
    pred = torch.full((2, 1, 4, 4), 9.0)
    pred[0, 0, :3] = 4.0
    pred[0, 0, 3, 0] = 2.0
    pred[1, 0, :1] = 2.0
    expected = torch.log(torch.tensor(2.0)) / 3
    assert torch.isclose(person_distance_loss(pred, target, instance), expected)
    target[1, 0, 0] = 0.0  # the second image's person has no valid depth: two people left
    assert torch.isclose(person_distance_loss(pred, target, instance), torch.log(torch.tensor(2.0)) / 2)


def test_person_distance_loss_in_total_loss():
    outputs = {"depth": torch.full((1, 1, 4, 4), 3.0, requires_grad=True), "seg": torch.zeros(1, 2, 4, 4)}
    depth = torch.full((1, 1, 8, 8), 3.0)
    labels = torch.zeros(1, 8, 8, dtype=torch.long)
    assert "person_distance" not in total_loss(outputs, depth, labels)
    config = LossConfig(person_distance_weight=2.0)
    empty = total_loss(outputs, depth, labels, config, torch.zeros(1, 8, 8, dtype=torch.long))
    empty["loss"].backward()  # no person: zero, with a gradient
    assert empty["person_distance"].item() == 0.0
    instance = torch.zeros(1, 8, 8, dtype=torch.long)
    instance[0, :4] = 1
    depth[..., :4, :] = 1.5  # the person is at half the predicted depth
    losses = total_loss(outputs, depth, labels, config, instance)
    assert torch.isclose(losses["person_distance"], torch.log(torch.tensor(2.0)))
    assert torch.isclose(losses["loss"], losses["depth"] + losses["seg"] + 2.0 * losses["person_distance"])
    with pytest.raises(ValueError, match="instance map"):
        total_loss(outputs, depth, labels, config)


def test_soft_person_iou_loss_scores_known_pixels_only():
    labels = torch.tensor([[[1, 1, 0, 255]]])
    logits = torch.zeros(1, 2, 1, 4)
    logits[:, 1, :, :2], logits[:, 0, :, 2:] = 20.0, 20.0  # sure and right; the unknown pixel says background
    assert soft_person_iou_loss(logits, labels).item() < 1e-6
    logits[0, :, 0, 3] = torch.tensor([0.0, 20.0])  # the unknown pixel now says person: still not counted
    assert soft_person_iou_loss(logits, labels).item() < 1e-6
    logits[0, :, 0, 2] = torch.tensor([0.0, 20.0])  # a background pixel says person: IoU 2 / 3
    assert torch.isclose(soft_person_iou_loss(logits, labels), torch.tensor(1 / 3), atol=1e-6)
    background = torch.tensor([20.0, 0.0]).view(1, 2, 1, 1).repeat(1, 1, 1, 4).requires_grad_()
    empty = soft_person_iou_loss(background, torch.zeros(1, 1, 4, dtype=torch.long))
    empty.backward()  # nothing is person on either side: zero, with a gradient
    assert empty.item() == 0.0


def test_seg_loss_at_label_size_scores_the_upsampled_logits():
    """A boundary between output cells is only right at the labels' size when the logits are upsampled."""
    logits = torch.zeros(1, 2, 1, 2)
    logits[0, 1] = torch.tensor([[-10.0, 10.0]])  # background left, person right
    labels = torch.tensor([[[0, 0, 1, 1]]])
    outputs = {"depth": torch.ones(1, 1, 1, 2), "seg": logits}
    depth = torch.ones(1, 1, 1, 4)
    shrunk = total_loss(outputs, depth, labels)["seg"]
    upsampled = total_loss(outputs, depth, labels, LossConfig(seg_at_label_size=True))["seg"]
    expected = torch.nn.functional.cross_entropy(
        torch.nn.functional.interpolate(logits, size=(1, 4), mode="bilinear", align_corners=False), labels)
    assert torch.isclose(upsampled, expected)
    assert not torch.isclose(upsampled, shrunk)
    with_iou = total_loss(outputs, depth, labels, LossConfig(seg_at_label_size=True, person_iou_weight=0.5))
    assert torch.isclose(with_iou["loss"], with_iou["depth"] + with_iou["seg"] + 0.5 * with_iou["person_iou"])
