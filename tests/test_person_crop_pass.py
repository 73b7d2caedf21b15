"""benchmarks/person_crop_pass.py: the window around a person, and both readings of its distance."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import load_script

from hdes.data.format import FORMAT, FrameRecord, Intrinsics, PersonRecord, depth_to_png, write_png, write_text
from hdes.data.splits import finalize

person_crop_pass = load_script("benchmarks/person_crop_pass.py")


@pytest.mark.parametrize("box, window", [
    ((slice(100, 140), slice(150, 170)), (60, 80, 120, 160)),  # centred on the box
    ((slice(0, 30), slice(0, 10)), (0, 0, 120, 160)),          # moved inside at the top left
    ((slice(200, 240), slice(300, 320)), (120, 160, 120, 160)),  # and at the bottom right
])
def test_the_window_is_centred_on_the_box_and_inside_the_frame(box, window):
    assert person_crop_pass.crop_window(box, (240, 320), 0.5) == window


class DepthInRed:
    """A stand-in Predictor that reads depth from the red channel (m × 20) and records its calls."""

    def __init__(self):
        self.calls = []

    def predict(self, rgb, *, intrinsics, full_resolution):
        self.calls.append((rgb.shape[:2], intrinsics))
        return SimpleNamespace(depth_m=rgb[..., 0].astype(np.float32) / 20)


def test_a_reader_of_the_pixels_is_exact_in_the_frame_and_in_the_window(tmp_path):
    h, w = 240, 320
    k = Intrinsics(259.0, 259.0, 159.5, 119.5)
    depth = np.full((h, w), 6.0, np.float32)
    mask = np.zeros((h, w), np.uint8)
    mask[60:160, 20:60] = 1  # near the left edge: its window is moved inside the frame
    depth[mask == 1] = 2.5
    rgb = np.repeat((depth * 20).astype(np.uint8)[..., None], 3, axis=2)
    root = tmp_path / "one"
    write_text(root / "dataset.json", json.dumps({"format": FORMAT, "name": "one", "max_depth_m": 10.0}))
    write_png(root / "rgb" / "000000.png", rgb)
    write_png(root / "depth" / "000000.png", depth_to_png(depth))
    write_png(root / "mask" / "000000.png", mask)
    person = PersonRecord(1, 2.5, (0.0, 0.0, 2.5), int(mask.sum()), (20, 60, 60, 160))
    write_text(root / "records" / "000000.json", FrameRecord("000000", "s", w, h, k, (person,), {}).to_json())
    finalize(root)

    reader = DepthInRed()
    (reading,) = person_crop_pass.person_log_ratios(reader, root, frames=1, ratio=0.5)
    assert reading["frame"] == pytest.approx(0, abs=1e-6) and reading["crop"] == pytest.approx(0, abs=1e-6)
    assert reading["wholly_inside"] is True
    (frame_hw, frame_k), (crop_hw, crop_k) = reader.calls
    assert frame_hw == (h, w) and frame_k == k
    assert crop_hw == (120, 160) and crop_k == Intrinsics(259.0, 259.0, 159.5, 69.5)  # window (50, 0, 120, 160)
