"""Real-photo compositing: what each operation does to the image, depth and labels."""

import numpy as np
import torch

from hdes.data.composite import CompositeConfig, PhotoCompositor, as_negative, paste_on, random_crop, texture_people


def rendered(height: int = 24, width: int = 32) -> dict:
    labels = torch.zeros(height, width).long()
    labels[6:18, 10:20] = 1
    return {"image": torch.full((3, height, width), 0.5), "depth": torch.full((1, height, width), 2.5),
            "labels": labels, "instance": labels.clone(), "intrinsics": torch.tensor([30.0, 30.0, 15.5, 11.5])}


PHOTO = torch.linspace(0, 1, 3 * 40 * 60).reshape(3, 40, 60)


def test_negative_is_all_background_without_depth():
    out = as_negative(rendered(), random_crop(PHOTO, (24, 32), torch.Generator().manual_seed(0)))
    assert out["labels"].sum() == 0 and out["instance"].sum() == 0 and out["depth"].sum() == 0
    assert out["image"].shape == (3, 24, 32)


def test_pasted_people_keep_exact_depth_and_the_background_loses_it():
    sample = rendered()
    crop = random_crop(PHOTO, (24, 32), torch.Generator().manual_seed(1))
    out = paste_on(sample, crop, torch.Generator().manual_seed(2))
    person = sample["labels"] == 1
    assert torch.equal(out["depth"][0][person], sample["depth"][0][person])
    assert out["depth"][0][~person].abs().sum() == 0
    assert torch.equal(out["labels"], sample["labels"])
    far = torch.zeros_like(person)
    far[:, :4] = True  # far from the person: the photo itself
    assert torch.allclose(out["image"][:, far], crop[:, far], atol=1e-5)


def test_texture_changes_only_people():
    sample = rendered()
    out = texture_people(sample, random_crop(PHOTO, (24, 32), torch.Generator().manual_seed(3)),
                         torch.Generator().manual_seed(4))
    person = sample["labels"] == 1
    assert torch.equal(out["image"][:, ~person], sample["image"][:, ~person])
    assert not torch.equal(out["image"][:, person], sample["image"][:, person])


def test_compositor_is_deterministic_for_a_generator_and_mixes_as_configured():
    photos = [(np.random.default_rng(k).random((50, 70, 3)) * 255).astype(np.uint8) for k in range(3)]
    compositor = PhotoCompositor(photos, CompositeConfig(negatives=0.3, backgrounds=0.4, textures=0.5))
    a = compositor(rendered(), torch.Generator().manual_seed(7))
    b = compositor(rendered(), torch.Generator().manual_seed(7))
    assert torch.equal(a["image"], b["image"]) and torch.equal(a["depth"], b["depth"])
    kinds = [compositor(rendered(), torch.Generator().manual_seed(k)) for k in range(60)]
    negatives = sum(int(s["labels"].sum() == 0) for s in kinds)
    pasted = sum(int(s["labels"].sum() > 0 and s["depth"][0, 0, 0] == 0) for s in kinds)
    assert 8 <= negatives <= 30 and 12 <= pasted <= 38
