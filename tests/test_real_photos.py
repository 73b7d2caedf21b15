"""The real-photo manifest is well-formed and keeps people out of training; the loader works on a tiny manifest."""

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hdes.data import real_photos as rp


def _entries():
    return rp.read_manifest().photos


def test_shipped_manifest_is_well_formed():
    m = rp.read_manifest()
    assert len(m.photos) > 0
    keys = [p.key for p in m.photos]
    assert len(keys) == len(set(keys)), "an image is listed twice"
    for p in m.photos:
        assert p.split in rp.SPLITS
        assert p.width > 0 and p.height > 0
        assert (p.path is None) != (p.module is None), f"{p.key}: give either a path or a module + resource"
        if p.path:
            assert p.path.startswith("/usr/share/"), f"{p.key}: Debian files live under /usr/share"
        else:
            assert p.resource and not Path(p.resource).is_absolute() and "site-packages" not in p.resource
    for name, cmd in m.install.items():
        assert name in cmd and ("apt-get install" in cmd or "pip install" in cmd)
    assert any(Path(v.key).name == "vtest.avi" for v in m.test_videos)


def test_splits_are_disjoint_and_people_never_trained_on():
    by_split = {s: {p.key for p in _entries() if p.split == s} for s in rp.SPLITS}
    assert by_split["train"] and by_split["test_negatives"] and by_split["test_people"]
    for a in rp.SPLITS:
        for b in rp.SPLITS:
            if a < b:
                assert not by_split[a] & by_split[b], f"{a} and {b} overlap"
    assert "vtest.avi" not in {Path(k).name for k in by_split["train"]}  # test-only footage


def test_held_out_negatives_follow_the_fixed_rule():
    for p in _entries():
        if p.split != "test_people":
            assert (p.split == "test_negatives") == rp.is_held_out(p.key), p.key


def _tiny_manifest(tmp_path: Path) -> Path:
    big = tmp_path / "big.png"
    Image.fromarray(np.full((300, 1000, 3), 200, np.uint8)).save(big)
    small = tmp_path / "small.jpg"
    Image.fromarray(np.zeros((40, 30, 3), np.uint8)).save(small)
    gray = tmp_path / "gray.png"
    Image.fromarray(np.zeros((50, 60), np.uint8)).save(gray)
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG not really")
    images = [{"package": "pkg-a", "path": str(p), "split": "train", "width": 1, "height": 1}
              for p in (big, small, gray, broken)]
    images += [{"package": "pkg-b", "path": str(tmp_path / "absent.jpg"), "split": "train", "width": 1, "height": 1},
               {"package": "pkg-a", "path": str(small), "split": "test_people", "width": 30, "height": 40}]
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"packages": {"pkg-a": {"source": "debian", "install": "apt-get install -y pkg-a"},
                                                 "pkg-b": {"source": "debian", "install": "apt-get install -y pkg-b"}},
                                    "images": images}))
    return manifest


def test_loader_on_a_tiny_manifest(tmp_path):
    manifest = _tiny_manifest(tmp_path)
    with pytest.warns(UserWarning, match="pkg-b.*apt-get install -y pkg-b"):
        paths = rp.photo_paths("train", manifest)
    assert [p.name for p in paths] == ["big.png", "small.jpg", "gray.png", "broken.png"]
    with warnings.catch_warnings(record=True) as caught:  # the missing package is reported once only
        warnings.simplefilter("always")
        rp.photo_paths("train", manifest)
    assert not [w for w in caught if "pkg-b" in str(w.message)]

    with pytest.warns(UserWarning, match="broken.png"):
        photos = rp.load_photos("train", max_side=100, manifest=manifest)
    assert [a.shape for a in photos] == [(30, 100, 3), (40, 30, 3), (50, 60, 3)]  # never upscaled
    assert all(a.dtype == np.uint8 for a in photos) and photos[0].mean() == pytest.approx(200, abs=1)
    assert rp.load_photos("train", max_side=100, manifest=manifest)[0] is photos[0]  # decoded once
    assert [a.shape for a in rp.load_photos("test_people", manifest=manifest)] == [(40, 30, 3)]
    with pytest.raises(ValueError, match="unknown split"):
        rp.photo_paths("val", manifest)


def test_malformed_manifest_names_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"images": [{"package": "x", "path": "/a.png", "split": "train"}], "packages": {}}')
    with pytest.raises(ValueError, match="bad.json.*'x'"):
        rp.read_manifest(bad)
