"""A Kinect-like depth sensor and an RGB camera response on top of exact renderings."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class DepthSensor:
    """Depth noise and dropouts.

    Axial noise sigma(z) = noise_base_m + noise_quad * (z - 0.4)^2 (Kinect v1 fit of Nguyen et
    al. 2012); readings outside [min_range_m, max_range_m] are 0; pixels at depth edges,
    on dark surfaces and beyond `far_dropout_from` of the range drop out at random.
    """

    min_range_m: float = 0.5
    max_range_m: float = 9.757
    noise_base_m: float = 0.0012
    noise_quad: float = 0.0019
    edge_jump_m: float = 0.1
    edge_dropout: float = 0.6
    dark_albedo: float = 0.05
    dark_dropout: float = 0.5
    far_dropout_from: float = 0.75

    def clean(self, depth_m: np.ndarray) -> np.ndarray:
        """Exact depth; 0 where nothing was hit or the reading would be out of range."""
        return np.where((depth_m >= self.min_range_m) & (depth_m <= self.max_range_m), depth_m, 0.0).astype(np.float32)

    def measure(self, depth_m: np.ndarray, albedo: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy depth (H, W) metres, 0 = no measurement."""
        depth = depth_m.astype(np.float64)
        sigma = self.noise_base_m + self.noise_quad * np.square(np.maximum(depth - 0.4, 0.0))
        noisy = depth + rng.standard_normal(depth.shape) * sigma
        jump = np.zeros(depth.shape, bool)
        dy = np.abs(np.diff(depth, axis=0)) > self.edge_jump_m
        dx = np.abs(np.diff(depth, axis=1)) > self.edge_jump_m
        jump[1:] |= dy
        jump[:-1] |= dy
        jump[:, 1:] |= dx
        jump[:, :-1] |= dx
        drop = jump & (rng.random(depth.shape) < self.edge_dropout)
        drop |= (albedo < self.dark_albedo) & (rng.random(depth.shape) < self.dark_dropout)
        far = np.clip((depth / self.max_range_m - self.far_dropout_from) / (1 - self.far_dropout_from), 0, 1)
        drop |= rng.random(depth.shape) < 0.5 * far
        measured = np.where(drop, 0.0, noisy)
        return self.clean(measured)


def camera_response(radiance: np.ndarray, rng: np.random.Generator, exposure: float = 1.0) -> np.ndarray:
    """Linear radiance (H, W, 3) -> uint8 sRGB-like image with shot noise.

    Auto-exposure maps the median luminance to mid-grey; `exposure` biases it (0.8-1.3 is usual).
    """
    luminance = radiance @ np.array([0.3, 0.59, 0.11], np.float32)
    gain = exposure * 0.45 / max(float(np.median(luminance)), 1e-3)
    exposed = 1.0 - np.exp(-radiance * gain)
    exposed = exposed + rng.standard_normal(exposed.shape) * 0.012
    return (np.clip(exposed, 0, 1) ** (1 / 2.2) * 255 + 0.5).astype(np.uint8)


def camera_effects(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random camera effects on (H, W, 3) uint8 RGB: white balance, vignetting, defocus or motion
    blur, sensor noise and JPEG artefacts (each with its own probability) -> (H, W, 3) uint8."""
    image = rgb.astype(np.float32) / 255.0
    h, w = image.shape[:2]
    image *= rng.uniform(0.85, 1.15, 3).astype(np.float32)  # white balance
    if rng.random() < 0.5:
        y, x = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((x - w / 2) / (w / 2)) ** 2 + ((y - h / 2) / (h / 2)) ** 2
        image *= (1 - rng.uniform(0.1, 0.45) * r2 / 2)[..., None]
    blur = rng.random()
    if blur < 0.25:  # defocus
        image = cv2.GaussianBlur(image, (0, 0), float(rng.uniform(0.5, 1.5)))
    elif blur < 0.45:  # motion along a random direction
        length = int(rng.integers(3, 8))
        kernel = np.zeros((length, length), np.float32)
        angle = rng.uniform(0, np.pi)
        for t in np.linspace(-0.5, 0.5, 2 * length):
            kernel[int(round((length - 1) / 2 + t * (length - 1) * np.sin(angle))),
                   int(round((length - 1) / 2 + t * (length - 1) * np.cos(angle)))] = 1
        image = cv2.filter2D(image, -1, kernel / kernel.sum())
    image += rng.standard_normal(image.shape).astype(np.float32) * rng.uniform(0.0, 0.03)
    out = (np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8)
    if rng.random() < 0.5:
        _, encoded = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(30, 90))])
        out = np.ascontiguousarray(cv2.imdecode(encoded, cv2.IMREAD_COLOR)[..., ::-1])
    return out
