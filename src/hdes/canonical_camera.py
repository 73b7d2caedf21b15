"""Canonical-camera depth (as in Metric3D): one network for cameras of any focal length.

A network sees pixels, not lenses: a person 3 m away through a 100 deg lens looks like a person
about 6 m away through a 63 deg one. So the network is trained to predict depth *as the
canonical camera would see it*, the target being depth_m / scale, and its output is brought
back to metres with the real camera's focal length:

    scale = (fx_px / width_px) / canonical_focal_ratio        metric depth = network depth * scale

Focal lengths are taken per image width, so resizing a frame does not change the scale, as long
as the network sees it at the width it was trained at. At another input width it sees people
larger or smaller than it learnt, so its canonical ratio changes in proportion
(`input_focal_ratio`).
"""

from __future__ import annotations


def camera_focal_ratio(name: str | None = None) -> float:
    """fx / width of a camera of the table (default: the shipped model's canonical camera)."""
    from .cameras import DEFAULT_CAMERA, get_camera  # here: hdes.cameras imports hdes.data, which imports us

    camera = get_camera(name or DEFAULT_CAMERA)
    return camera.focal_px / camera.width


def depth_scale(fx_px: float, width_px: float, canonical_focal_ratio: float | None) -> float:
    """Metres per unit of network depth for a frame `width_px` wide with focal length `fx_px`;
    1 for a model trained without a canonical camera (canonical_focal_ratio None)."""
    if canonical_focal_ratio is None:
        return 1.0
    if not (fx_px > 0 and width_px > 0):
        raise ValueError(f"focal length {fx_px} px and width {width_px} px must be positive")
    return (fx_px / width_px) / canonical_focal_ratio


def input_focal_ratio(canonical_focal_ratio: float | None, trained_width_px: int | None,
                      input_width_px: int | None) -> float | None:
    """The canonical focal ratio of a network trained on inputs trained_width_px wide, run on inputs
    input_width_px wide: it judges distance by sizes in its own pixels, so at twice the width a person
    looks twice as near, as through a lens of twice the focal length. Unchanged when a width is unknown."""
    if canonical_focal_ratio is None or not trained_width_px or not input_width_px:
        return canonical_focal_ratio
    return canonical_focal_ratio * trained_width_px / input_width_px
