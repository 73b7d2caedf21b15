import re
from pathlib import Path

import pytest
import torch

from hdes import models
from hdes.losses import total_loss
from hdes.models.aspp import ASPP
from hdes.models.complexity import count_macs, count_parameters

SIZES = [(224, 224), (240, 320), (424, 512), (480, 640)]
PAPER_MODELS = {"hdesnet", "fastdepth", "espnet", "lednet", "liteseg", "dfanet"}


@pytest.fixture(scope="module")
def built():
    torch.manual_seed(0)
    return {name: models.build(name).eval() for name in models.names()}


def test_registry_lists_the_paper_models():
    assert PAPER_MODELS <= set(models.names())


@pytest.mark.parametrize("name", sorted(PAPER_MODELS))
@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_output_contract(built, name, size):
    model = built[name]
    with torch.no_grad():
        out = model(torch.rand(1, 3, *size))
    h, w = model.output_size(*size)
    expected_stride = 2 if name == "hdesnet" else 1
    assert (h, w) == (size[0] // expected_stride, size[1] // expected_stride)
    assert out["depth"].shape == (1, 1, h, w)
    assert out["seg"].shape == (1, 2, h, w)
    assert torch.isfinite(out["depth"]).all() and torch.isfinite(out["seg"]).all()
    assert (out["depth"] >= 0).all()


@pytest.mark.parametrize("name", sorted(PAPER_MODELS))
def test_num_classes_option(name):
    model = models.build(name, num_classes=5).eval()
    with torch.no_grad():
        out = model(torch.rand(1, 3, 64, 64))
    assert out["seg"].shape[1] == 5


def test_bad_inputs_raise_clear_errors(built):
    model = built["hdesnet"]
    with pytest.raises(ValueError, match=r"\(B, 3, H, W\)"):
        model(torch.rand(1, 4, 64, 64))
    with pytest.raises(ValueError, match="at least 32x32"):
        model(torch.rand(1, 3, 16, 64))
    with pytest.raises(TypeError, match="divide uint8 by 255"):
        model(torch.zeros(1, 3, 64, 64, dtype=torch.uint8))


def test_unknown_model_and_option():
    with pytest.raises(ValueError, match="choose one of"):
        models.build("nope")
    with pytest.raises(TypeError, match="has no option colour"):
        models.build("hdesnet", colour=1)
    with pytest.raises(ValueError, match="unknown ASPP preset"):
        models.build("hdesnet", aspp="fancy")
    with pytest.raises(ValueError, match="unknown backbone"):
        models.build("hdesnet", backbone="alexnet")


@pytest.mark.parametrize("name", sorted(PAPER_MODELS))
def test_one_step_lowers_the_loss(name):
    torch.manual_seed(0)
    model = models.build(name).train()
    image = torch.rand(2, 3, 64, 64)
    depth = torch.rand(2, 1, 64, 64) * 4 + 0.5
    depth[:, :, :8] = 0  # invalid rows
    labels = (torch.rand(2, 64, 64) > 0.7).long()
    optimizer = torch.optim.SGD(model.parameters(), lr=1e-2, momentum=0.9)

    def loss_value() -> torch.Tensor:
        torch.manual_seed(1)  # same dropout masks for both evaluations
        return total_loss(model(image), depth, labels)["loss"]

    before = loss_value()
    optimizer.zero_grad()
    before.backward()
    optimizer.step()
    with torch.no_grad():
        after = loss_value()
    assert after < before


def _aspp(model) -> ASPP:
    return model.context


def test_aspp_presets_build_what_they_say():
    original = _aspp(models.build("hdesnet", aspp="original"))
    optimized = _aspp(models.build("hdesnet", aspp="optimized"))
    released = _aspp(models.build("hdesnet", aspp="released"))
    rates = lambda aspp: [  # noqa: E731
        (branch[0][0].dilation[0] if isinstance(branch, models.hdesnet.DepthwiseSeparable) else 1)
        for branch in aspp.branches if not isinstance(branch, models.aspp.ImagePooling)
    ]
    assert len(original.branches) == 5 and rates(original) == [1, 3, 6, 9]
    assert isinstance(original.branches[-1], models.aspp.ImagePooling)
    assert len(optimized.branches) == 4 and rates(optimized) == [1, 5, 9, 5]
    assert not any(isinstance(b, models.aspp.ImagePooling) for b in optimized.branches)
    assert rates(released) == [1, 5, 9]
    # released concatenates the 1024-ch backbone output before projecting to 96
    assert released.project[0].in_channels == 1024 + 3 * 96
    assert optimized.project[0].in_channels == 4 * 96


def test_optimized_aspp_is_cheaper_than_original():
    for height, width in [(224, 224), (240, 320)]:
        original = count_macs(models.build("hdesnet", aspp="original"), height, width)
        optimized = count_macs(models.build("hdesnet", aspp="optimized"), height, width)
        assert optimized < original
    assert count_parameters(models.build("hdesnet")) < count_parameters(models.build("hdesnet", aspp="original"))


def test_without_aspp_and_fusion():
    no_aspp = models.build("hdesnet", aspp=None)
    assert not any(isinstance(m, ASPP) for m in no_aspp.modules())
    # fusion adds no parameters but changes the depth output (train mode: BN on batch statistics)
    torch.manual_seed(0)
    fused = models.build("hdesnet").train()
    unfused = models.build("hdesnet", fuse=False).train()
    unfused.load_state_dict(fused.state_dict())
    image = torch.rand(2, 3, 64, 64)
    with torch.no_grad():
        assert not torch.allclose(fused(image)["depth"], unfused(image)["depth"])
        assert torch.allclose(fused(image)["seg"], unfused(image)["seg"])


def test_refined_model_grows_from_unrefined_weights():
    """--init from weights without the refinement: every old tensor loads, the new layers start at a
    zero residual (the same outputs), and they do learn; a plain load still says what does not fit."""
    from hdes.engine.checkpoint import CheckpointError, load_weights

    torch.manual_seed(0)
    plain = models.build("hdesnet").eval()
    refined = models.build("hdesnet", refine=True).eval()
    checkpoint = {"model": plain.state_dict(), "config": {"model": "hdesnet", "model_options": {}}, "path": "w.pt"}
    with pytest.raises(CheckpointError, match="w.pt: weights do not fit hdesnet\\(refine=True\\)"):
        load_weights(refined, checkpoint, "hdesnet", {"refine": True})
    load_weights(refined, checkpoint, "hdesnet", {"refine": True}, grow=True)
    image = torch.rand(2, 3, 64, 96)
    with torch.no_grad():
        before, after = plain(image), refined(image)
    assert after["seg"].shape == (2, 2, 32, 48)
    assert torch.equal(before["seg"], after["seg"]) and torch.equal(before["depth"], after["depth"])
    refined.train()
    labels = torch.randint(0, 2, (2, 32, 48))
    total_loss(refined(image), torch.rand(2, 1, 32, 48) + 1, labels)["loss"].backward()
    assert refined.refine_seg[-1].weight.grad.abs().sum() > 0


def test_a_wider_decoder_grows_from_narrower_weights():
    """--init of a wider decoder (--model-option channels=...) from narrower weights: the same outputs
    at first (the new channels are read with zero weights), the new channels learn, and a plain
    load still says what does not fit."""
    from hdes.engine.checkpoint import CheckpointError, load_weights

    torch.manual_seed(0)
    narrow = models.build("hdesnet", channels=16, refine=True).train()
    with torch.no_grad():  # batch statistics into the running ones, so eval mode is not an identity BN
        narrow(torch.rand(4, 3, 64, 96))
    narrow.eval()
    wide = models.build("hdesnet", channels=24, refine=True).eval()
    checkpoint = {"model": narrow.state_dict(), "config": {"model": "hdesnet", "model_options": {
        "channels": 16, "refine": True}}, "path": "w.pt"}
    with pytest.raises(CheckpointError, match="w.pt: weights do not fit .*channels=16 there vs 24 here"):
        load_weights(wide, checkpoint, "hdesnet", {"channels": 24, "refine": True})
    load_weights(wide, checkpoint, "hdesnet", {"channels": 24, "refine": True}, grow=True)
    image = torch.rand(2, 3, 64, 96)
    with torch.no_grad():
        before, after = narrow(image), wide(image)
    assert torch.allclose(before["seg"], after["seg"], atol=1e-5)
    assert torch.allclose(before["depth"], after["depth"], atol=1e-5)
    wide.train()
    labels = torch.randint(0, 2, (2, 32, 48))
    total_loss(wide(image), torch.rand(2, 1, 32, 48) + 1, labels)["loss"].backward()
    assert wide.depth_out.weight.grad[:, 16:].abs().sum() > 0  # the new channels' outgoing weights learn
    wide_checkpoint = {**checkpoint, "model": wide.state_dict(), "config": {"model": "hdesnet", "model_options": {
        "channels": 24, "refine": True}}}
    with pytest.raises(CheckpointError, match="w.pt: a 24-channel decoder cannot shrink to 16 channels"):
        load_weights(narrow, wide_checkpoint, "hdesnet", {"channels": 16, "refine": True}, grow=True)


@pytest.mark.parametrize("backbone", models.BACKBONES)
@pytest.mark.parametrize("output_stride", [16, 32])
def test_backbones_and_output_stride(backbone, output_stride):
    model = models.build("hdesnet", backbone=backbone, output_stride=output_stride).eval()
    assert model.backbone.output_stride == output_stride
    with torch.no_grad():
        low, high = model.backbone(torch.rand(1, 3, 64, 96))
        out = model(torch.rand(1, 3, 64, 96))
    assert low.shape[-2:] == (16, 24)
    assert high.shape[-2:] == (64 // output_stride, 96 // output_stride)
    assert out["depth"].shape == (1, 1, 32, 48)


def test_width_multiplier_shrinks_mobilenet():
    assert count_parameters(models.build("hdesnet", width_mult=0.5)) < count_parameters(models.build("hdesnet"))


def test_parameter_counts_match_the_readme_table():
    """Every registered model's parameter count as the README's `hdes models` table prints it (M, 3 decimals)."""
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    table = dict(re.findall(r"^\| (\w+)\s*\| (\d+\.\d{3})\s*\| [\d.]+\s*\|", readme, re.M))
    assert set(models.names()) <= set(table), sorted(set(models.names()) - set(table))
    counted = {name: f"{count_parameters(models.build(name)) / 1e6:.3f}" for name in models.names()}
    assert counted == {name: table[name] for name in models.names()}


def test_published_parameter_counts():
    """Within the tolerance explained in the README's parameter table."""
    millions = {name: count_parameters(models.build(name)) / 1e6 for name in PAPER_MODELS}
    assert abs(millions["espnet"] - 0.36) < 0.02
    assert millions["lednet"] < 1.0
    assert abs(millions["fastdepth"] - 3.93) < 0.1
