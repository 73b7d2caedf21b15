"""Real photographs in training samples, so that "photograph" carries no label (sim-to-real).

Three ways, each on a sample dict of `transforms` (image (3, H, W) float [0, 1], depth (1, H, W)
m, labels and instance (H, W) long):

- negative: the whole sample becomes a crop of a person-free photo: every pixel background,
  no depth (left out of the depth loss);
- background: the rendered people are pasted onto a photo crop, their colour pulled towards
  the photo's, blurred like it and feathered at the edge; background depth is unknown, so it
  is set invalid, the people's depth stays exact;
- texture: the people's surface takes the colours of a photo crop, keeping the rendered shading,
  so real textures appear on people as well as around them.

Composites then get one photometric treatment over the whole frame (colour cast, blur, noise,
grayscale), so that the pasted parts and the photo share one camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class CompositeConfig:
    negatives: float = 0.0  # share of samples replaced by a photo crop
    backgrounds: float = 0.0  # share of samples whose background becomes a photo crop
    textures: float = 0.0  # share of samples whose people are textured with a photo crop


def _uniform(generator: torch.Generator | None, low: float = 0.0, high: float = 1.0) -> float:
    return low + (high - low) * float(torch.rand((), generator=generator))


def random_crop(photo: torch.Tensor, size: tuple[int, int], generator: torch.Generator | None = None
                ) -> torch.Tensor:
    """A random crop of photo (3, h, w) float [0, 1] with the aspect of `size` (H, W), 25-100 % of
    the largest such crop, resized to `size` and flipped at random: (3, H, W)."""
    height, width = size
    _, ph, pw = photo.shape
    largest = min(ph / height, pw / width)
    scale = largest * _uniform(generator, 0.5, 1.0)
    ch, cw = max(1, int(height * scale)), max(1, int(width * scale))
    top = int(torch.randint(0, ph - ch + 1, (), generator=generator))
    left = int(torch.randint(0, pw - cw + 1, (), generator=generator))
    crop = photo[:, top:top + ch, left:left + cw]
    if _uniform(generator) < 0.5:
        crop = crop.flip(-1)
    return F.interpolate(crop[None], size=size, mode="bilinear", align_corners=False, antialias=True)[0]


def _blur(image: torch.Tensor, sigma: float) -> torch.Tensor:
    """Gaussian blur of (C, H, W) with standard deviation `sigma` pixels (no-op below 0.3)."""
    if sigma < 0.3:
        return image
    radius = int(3 * sigma + 0.5)
    x = torch.arange(-radius, radius + 1, dtype=image.dtype)
    kernel = torch.exp(-x * x / (2 * sigma * sigma))
    kernel = kernel / kernel.sum()
    c = image.shape[0]
    rows, columns = kernel.view(1, 1, 1, -1).repeat(c, 1, 1, 1), kernel.view(1, 1, -1, 1).repeat(c, 1, 1, 1)
    out = F.conv2d(F.pad(image[None], (radius, radius, 0, 0), mode="replicate"), rows, groups=c)
    out = F.conv2d(F.pad(out, (0, 0, radius, radius), mode="replicate"), columns, groups=c)
    return out[0]


def photometric(image: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
    """One camera over a whole composite (3, H, W): colour cast and gain, maybe blur, noise, grayscale."""
    gains = 1 + (torch.rand(3, generator=generator) * 2 - 1) * 0.12
    image = image * gains[:, None, None] * _uniform(generator, 0.75, 1.25)
    image = _blur(image, _uniform(generator, 0.0, 1.2))
    image = image + torch.randn(image.shape, generator=generator) * _uniform(generator, 0.0, 0.03)
    if _uniform(generator) < 0.1:
        image = image.mean(0, keepdim=True).expand(3, -1, -1)
    return image.clamp(0, 1)


def _people(sample: dict) -> torch.Tensor:
    """(1, H, W) float: 1 on person pixels (labels 1), else 0."""
    return (sample["labels"] == 1).float()[None]


def as_negative(sample: dict, photo_crop: torch.Tensor) -> dict:
    """The sample replaced by a person-free photo crop (3, H, W): all background, depth unknown."""
    return {**sample, "image": photo_crop, "depth": torch.zeros_like(sample["depth"]),
            "labels": torch.zeros_like(sample["labels"]), "instance": torch.zeros_like(sample["instance"])}


def paste_on(sample: dict, photo_crop: torch.Tensor, generator: torch.Generator | None = None) -> dict:
    """The sample's people on a photo crop (3, H, W), matched in colour and blur, edges feathered;
    background depth set invalid."""
    person = _people(sample)
    image = sample["image"]
    if person.sum() > 0:
        pull = _uniform(generator, 0.2, 0.6)  # move the people's mean colour part of the way to the photo's
        people_mean = (image * person).sum((1, 2)) / person.sum()
        shift = pull * (photo_crop.mean((1, 2)) - people_mean)
        image = (image + shift[:, None, None]).clamp(0, 1)
    image = _blur(image, _uniform(generator, 0.0, 0.8))
    alpha = _blur(person, 0.6).clamp(0, 1) if _uniform(generator) < 0.7 else person
    composite = alpha * image + (1 - alpha) * photo_crop
    depth = torch.where(person > 0, sample["depth"], torch.zeros_like(sample["depth"]))
    return {**sample, "image": composite, "depth": depth}


def texture_people(sample: dict, photo_crop: torch.Tensor, generator: torch.Generator | None = None) -> dict:
    """The people's colours taken from a photo crop (3, H, W), keeping their rendered shading."""
    person = _people(sample)
    if person.sum() == 0:
        return sample
    image = sample["image"]
    luminance = image.mean(0, keepdim=True)
    shading = (luminance / ((luminance * person).sum() / person.sum()).clamp(min=1e-3)).clamp(0, 2)
    textured = (photo_crop * shading).clamp(0, 1)
    amount = _uniform(generator, 0.4, 1.0)
    return {**sample, "image": torch.where(person > 0, (1 - amount) * image + amount * textured, image)}


class PhotoCompositor:
    """Applies a CompositeConfig with photos (a list of (H, W, 3) uint8 RGB arrays)."""

    def __init__(self, photos: list[np.ndarray], config: CompositeConfig):
        if not photos and (config.negatives or config.backgrounds or config.textures):
            raise ValueError("no real photos to composite with; install them with scripts/install_real_photos.sh")
        self.photos = [torch.from_numpy(np.array(p)).permute(2, 0, 1) for p in photos]  # copies: writable
        self.config = config

    def _crop(self, size: tuple[int, int], generator: torch.Generator | None) -> torch.Tensor:
        photo = self.photos[int(torch.randint(0, len(self.photos), (), generator=generator))]
        return random_crop(photo.float() / 255.0, size, generator)

    def __call__(self, sample: dict, generator: torch.Generator | None = None) -> dict:
        c = self.config
        size = tuple(sample["image"].shape[-2:])
        draw = _uniform(generator)
        composited = True
        if draw < c.negatives:
            sample = as_negative(sample, self._crop(size, generator))
        elif draw < c.negatives + c.backgrounds:
            sample = paste_on(sample, self._crop(size, generator), generator)
        else:
            composited = False
        if c.textures and _uniform(generator) < c.textures:
            sample = texture_people(sample, self._crop(size, generator), generator)
            composited = True
        if composited:
            sample = {**sample, "image": photometric(sample["image"], generator)}
        return sample
