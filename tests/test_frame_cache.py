"""The memory-mapped frame cache gives the samples the PNG path gives, and follows its dataset."""

import json

import pytest
import torch

from hdes.data.dataset import RGBDPersonDataset
from hdes.data.frame_cache import cache_folder
from hdes.data.synth.generator import SynthConfig, generate
from hdes.data.transforms import Transform, TransformConfig

SIZE = (48, 64)


@pytest.fixture(scope="module")
def synth_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("cache") / "set"
    generate(SynthConfig(frames=6, seed=4, width=96, height=72), out, progress=False)
    return out


def test_cached_samples_equal_decoded_and_resized_ones(synth_set):
    resized = Transform(TransformConfig(False, resize=SIZE))
    decoded = RGBDPersonDataset(synth_set, None, transform=resized)
    cached = RGBDPersonDataset(synth_set, None, transform=resized, cache_size=SIZE)
    assert (cache_folder(synth_set, SIZE) / "meta.json").is_file()
    for i in range(len(decoded)):
        a, b = decoded[i], cached[i]
        assert b["image"].shape == (3, *SIZE) and a["frame"] == b["frame"]
        assert torch.allclose(a["image"], b["image"], atol=1 / 255 + 1e-6)
        for key in ("depth", "labels", "instance"):
            assert torch.allclose(a[key].float(), b[key].float(), atol=5e-4), key  # depth: 1 mm steps
        assert torch.allclose(a["intrinsics"], b["intrinsics"], atol=1e-4)
    assert (cached[0]["labels"] == 1).any()


def test_a_cache_of_another_index_is_rebuilt(synth_set):
    RGBDPersonDataset(synth_set, None, cache_size=SIZE)
    meta_path = cache_folder(synth_set, SIZE) / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "fingerprint": "an older index"}))
    (cache_folder(synth_set, SIZE) / "rgb.npy").write_bytes(b"truncated")
    dataset = RGBDPersonDataset(synth_set, "train", cache_size=SIZE)
    assert json.loads(meta_path.read_text())["fingerprint"] == meta["fingerprint"]
    assert dataset[0]["image"].shape == (3, *SIZE)
