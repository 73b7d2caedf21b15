"""HDES-Net (An et al.): MobileNetV1 + ASPP encoder, stride-4 decoder, depth and segmentation branches.

    RGB (B,3,H,W) ─ backbone ─ high (1024, H/32) ─ ASPP ─ 96 ─ upsample ×8 ─┐
                        └──── low (128, H/4) ────────────────────────────┴─ concat
      ─ 2× DWSep 3×3 → 96 ─┬─ seg branch:   DWSep 3×3 → s ──────── 1×1 → classes ─┐
                           └─ depth branch: DWSep 3×3 → d (+ s if fuse) ─ 1×1 → 1 ──┴─ upsample ×2
      → depth (B,1,H/2,W/2) metres, seg (B,classes,H/2,W/2) logits

With refine=True (beyond the paper) the segmentation logits, which the decoder computes at stride 4,
get a residual at stride 2 from the image itself, so that person edges can follow image edges:
    RGB ─ 3×3 conv s2 → 16 ─┬─ concat upsampled logits ─ 2× DWSep 3×3 → 32 ─ 1×1 → classes (+ logits)
The residual's last layer starts at zero: a refined model grown from unrefined weights (`hdes
train --init`) starts out predicting exactly what they did.
"""

from __future__ import annotations

import torch
from torch import nn

from .aspp import ASPP, ASPPConfig, resolve_aspp
from .backbones import build_backbone
from .base import DepthSegNet, depth_output_conv, upsample_to
from .blocks import DepthwiseSeparable, conv_bn_act
from .registry import register

REFINE_IMAGE_CHANNELS = 16  # image features of the refinement at stride 2
REFINE_CHANNELS = 32


class HDESNet(DepthSegNet):
    """HDES-Net. Output at half the input resolution; inputs padded to a multiple of 4."""

    grown_modules = ("refine_image", "refine_seg")  # option-only layers that --init weights may lack

    def __init__(
        self,
        num_classes: int = 2,
        *,
        backbone: str = "mobilenet_v1",
        width_mult: float = 1.0,
        aspp: str | ASPPConfig | None = "optimized",
        fuse: bool = True,
        output_stride: int = 32,
        channels: int = 96,
        refine: bool = False,
    ):
        super().__init__(num_classes, input_multiple=4, output_stride=2)
        self.backbone = build_backbone(backbone, width_mult=width_mult, output_stride=output_stride)
        aspp_config = resolve_aspp(aspp)
        high = self.backbone.high_channels
        # "w/o ASPP": a 1×1 projection stands in for the pyramid so the decoder is unchanged.
        self.channels = channels  # of the context features and the decoder
        self.context = ASPP(high, channels, aspp_config) if aspp_config else conv_bn_act(high, channels, 1)
        self.decoder = nn.Sequential(
            DepthwiseSeparable(channels + self.backbone.low_channels, channels),
            DepthwiseSeparable(channels, channels),
        )
        self.fuse = fuse
        self.seg_features = DepthwiseSeparable(channels, channels)
        self.depth_features = DepthwiseSeparable(channels, channels)
        self.seg_out = nn.Conv2d(channels, num_classes, 1)
        self.depth_out = depth_output_conv(channels)
        if refine:
            self.refine_image = conv_bn_act(3, REFINE_IMAGE_CHANNELS, 3, stride=2)
            self.refine_seg = nn.Sequential(
                DepthwiseSeparable(REFINE_IMAGE_CHANNELS + num_classes, REFINE_CHANNELS),
                DepthwiseSeparable(REFINE_CHANNELS, REFINE_CHANNELS),
                nn.Conv2d(REFINE_CHANNELS, num_classes, 1),
            )
            nn.init.zeros_(self.refine_seg[-1].weight)
            nn.init.zeros_(self.refine_seg[-1].bias)
        self.refine = refine

    def widened_state(self, state: dict[str, torch.Tensor], saved_options: dict) -> dict[str, torch.Tensor]:
        """Weights of a decoder `saved_options["channels"]` wide (the options they were trained with,
        defaults filled in) grown to this model's width, computing the same function.

        Every tensor dimension made of k blocks of the old width (ASPP branches, the decoder) plus a fixed
        tail (the backbone's low features) keeps its old entries in their blocks; the new channels keep
        this model's initial weights for what they compute, and zero weights where old channels would
        read them (Net2WiderNet with zero outgoing weights), so they start silent and learn.
        """
        grown, width, channels = self.state_dict(), self.channels, saved_options["channels"]
        if channels == width:
            return state
        if channels > width:
            raise ValueError(f"a {channels}-channel decoder cannot shrink to {width} channels; train the narrower "
                             f"one from scratch or pass --model-option channels={channels}")
        widened = {}
        for name, old in state.items():
            new = grown.get(name)
            if new is None or new.shape == old.shape:
                widened[name] = old
                continue
            index = [_grown_positions(o, n, channels, width) for o, n in zip(old.shape, new.shape)]
            out = new.clone()
            if out.dim() == 4 and out.shape[1] != old.shape[1]:  # a convolution reading the new channels
                silent = torch.ones(out.shape[1], dtype=torch.bool)
                silent[index[1]] = False
                out[:, silent] = 0
            out[torch.meshgrid(*index, indexing="ij")] = old
            widened[name] = out
        return widened

    def predict(self, x: torch.Tensor) -> torch.Tensor:
        low, high = self.backbone(x)
        context = upsample_to(self.context(high), low)
        merged = self.decoder(torch.cat([context, low], dim=1))
        seg = self.seg_features(merged)
        depth = self.depth_features(merged)
        if self.fuse:
            depth = depth + seg
        joint = torch.cat([self.depth_out(depth), self.seg_out(seg)], dim=1)
        joint = upsample_to(joint, (2 * joint.shape[-2], 2 * joint.shape[-1]))
        if self.refine:
            logits = joint[:, 1:]
            residual = self.refine_seg(torch.cat([self.refine_image(x), logits], dim=1))
            joint = torch.cat([joint[:, :1], logits + residual], dim=1)
        return joint


def _grown_positions(old: int, new: int, channels: int, width: int) -> torch.Tensor:
    """Where the `old` entries of a dimension go when each of its blocks of `channels` grows to
    `width` (a fixed tail after the blocks keeps its size): (old,) indices into `new`."""
    if old == new:
        return torch.arange(old)
    blocks, rest = divmod(new - old, width - channels)
    if rest or blocks < 1 or old < blocks * channels:
        raise ValueError(f"a dimension of {old} does not grow to {new} by {channels} -> {width} channels")
    i = torch.arange(old)
    inside = i < blocks * channels
    return torch.where(inside, i // channels * width + i % channels, i + blocks * (width - channels))


@register("hdesnet")
def hdesnet(
    *,
    num_classes: int = 2,
    backbone: str = "mobilenet_v1",
    width_mult: float = 1.0,
    aspp: str | None = "optimized",
    fuse: bool = True,
    output_stride: int = 32,
    channels: int = 96,
    refine: bool = False,
) -> HDESNet:
    """HDES-Net; the defaults are the paper's optimized configuration.

    aspp: "optimized" (paper text), "original" (1, 3, 6, 9 + pooling), "released" (authors' code)
    or None (w/o ASPP). fuse: add semantic-branch features into the depth branch.
    backbone: mobilenet_v1, mobilenet_v2, resnet18, resnet50 or vgg16. output_stride: 32 or 16.
    refine: a stride-2 refinement of the segmentation from the image (not in the paper).
    """
    return HDESNet(num_classes, backbone=backbone, width_mult=width_mult, aspp=aspp, fuse=fuse,
                   output_stride=output_stride, channels=channels, refine=refine)


#: The paper's ablations and backbone variants, and this project's refinement and wider decoders, as options
#: of `hdesnet`.
VARIANTS: dict[str, dict[str, object]] = {
    "hdesnet": {},
    "hdesnet-no-aspp": {"aspp": None},
    "hdesnet-no-fuse": {"fuse": False},
    "hdesnet-aspp-original": {"aspp": "original"},
    "hdesnet-aspp-released": {"aspp": "released"},
    "hdesnet-os16": {"output_stride": 16},
    "hdesnet-mobilenet_v2": {"backbone": "mobilenet_v2"},
    "hdesnet-resnet18": {"backbone": "resnet18"},
    "hdesnet-resnet50": {"backbone": "resnet50"},
    "hdesnet-vgg16": {"backbone": "vgg16"},
    "hdesnet-refine": {"refine": True},
    # wider decoders on the refined model (the shipped one has 96 channels), grown from its weights by --init
    "hdesnet-refine-c128": {"refine": True, "channels": 128},
    "hdesnet-refine-c160": {"refine": True, "channels": 160},
}
