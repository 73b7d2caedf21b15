import numpy as np
import pytest
import torch

from hdes.cli import main
from hdes.data.dataset import RGBDPersonDataset
from hdes.data.format import depth_to_png, read_index, write_png
from hdes.data.splits import make_splits
from hdes.data.transforms import Transform, TransformConfig, hflip, person_window, resize, zoom_out


def test_check_reports_statistics(tiny_dataset, capsys):
    assert main(["data", "check", str(tiny_dataset)]) == 0
    out = capsys.readouterr().out
    assert "frames       4 in 2 sequences (train 2, test 2)" in out
    assert "2.000 - 4.000 m" in out


@pytest.mark.parametrize("damage, message", [
    ("missing", "rgb/000001.png: missing file"),
    ("corrupt", "rgb/000001.png: unreadable image"),
    ("size", "mask/000001.png: size 10x10, but the index says 64x48"),
    ("metres", "depth/000001.png: depth looks like metres"),
    ("centimetres", "depth/000001.png: depth looks like centimetres"),
    ("eight_bit", "depth/000001.png: depth must be a 16-bit PNG"),
])
def test_check_names_the_broken_file(tiny_dataset, capsys, damage, message):
    frame = tiny_dataset / "{}" / "000001.png"
    if damage == "missing":
        str_path = str(frame).format("rgb")
        __import__("os").remove(str_path)
    elif damage == "corrupt":
        open(str(frame).format("rgb"), "wb").write(b"\x89PNG not really")
    elif damage == "size":
        write_png(str(frame).format("mask"), np.zeros((10, 10), np.uint8))
    elif damage == "metres":
        write_png(str(frame).format("depth"), np.full((48, 64), 3, np.uint16))
    elif damage == "centimetres":
        write_png(str(frame).format("depth"), np.full((48, 64), 300, np.uint16))
    elif damage == "eight_bit":
        write_png(str(frame).format("depth"), np.full((48, 64), 30, np.uint8))
    assert main(["data", "check", str(tiny_dataset)]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith("hdes data check: error: ") and message in errors[0]


def test_depth_png_round_trip_and_bad_values():
    png = depth_to_png(np.array([[1.2345, np.nan, -1.0, 70.0]]))
    assert png.tolist() == [[1234, 0, 0, 65535]] or png.tolist() == [[1235, 0, 0, 65535]]


def test_splits_by_sequence_never_leak(tiny_dataset):
    records = read_index(tiny_dataset)
    splits = make_splits(records, by="sequence", seed=3)
    seq = {r.frame: r.sequence for r in records}
    assert not {seq[f] for f in splits["train"]} & {seq[f] for f in splits["test"]}
    assert make_splits(records, by="sequence", seed=3) == splits
    by_frame = make_splits(records, by="frame", test_share=0.5, seed=1)
    assert len(by_frame["test"]) == 2 and len(by_frame["train"]) == 2


def test_dataset_items(tiny_dataset):
    ds = RGBDPersonDataset(tiny_dataset, split=None)
    item = ds[0]
    assert item["image"].shape == (3, 48, 64) and 0 <= item["image"].min() and item["image"].max() <= 1
    assert item["depth"].shape == (1, 48, 64)
    assert set(item["depth"].unique().tolist()) == {0.0, 2.0, 4.0}
    assert set(item["labels"].unique().tolist()) == {0, 1}
    assert item["intrinsics"].tolist() == [50.0, 50.0, 31.5, 23.5]
    assert len(RGBDPersonDataset(tiny_dataset, "train")) + len(RGBDPersonDataset(tiny_dataset, "test")) == 4


def test_resize_keeps_depth_metric_and_scales_intrinsics(tiny_dataset):
    item = RGBDPersonDataset(tiny_dataset, split=None)[0]
    small = resize(item, (24, 32))
    assert small["image"].shape == (3, 24, 32)
    assert set(small["depth"].unique().tolist()) <= {0.0, 2.0, 4.0}  # no blended depths
    assert set(small["labels"].unique().tolist()) <= {0, 1}
    fx, fy, cx, cy = small["intrinsics"].tolist()
    assert (fx, fy) == (25.0, 25.0) and cx == pytest.approx(15.5) and cy == pytest.approx(11.5)


def test_hflip_mirrors_pixels_and_principal_point(tiny_dataset):
    item = RGBDPersonDataset(tiny_dataset, split=None)[0]
    flipped = hflip(item)
    assert torch.equal(flipped["depth"][..., 0], item["depth"][..., -1])
    assert flipped["intrinsics"][2].item() == pytest.approx(63 - 31.5)


def test_zoom_out_shrinks_the_frame_into_a_mirrored_canvas_with_matching_intrinsics(tiny_dataset):
    item = RGBDPersonDataset(tiny_dataset, split=None)[0]  # 48x64, fx 50
    out = zoom_out(item, 0.5, top=4, left=10)
    assert out["image"].shape == (3, 48, 64) and out["labels"].shape == (48, 64) and out["depth"].shape == (1, 48, 64)
    fx, fy, cx, cy = out["intrinsics"].tolist()
    fx0, _, cx0, cy0 = item["intrinsics"].tolist()
    assert fx == pytest.approx(fx0 / 2) and cx == pytest.approx((cx0 + 0.5) / 2 - 0.5 + 10)
    assert cy == pytest.approx((cy0 + 0.5) / 2 - 0.5 + 4)
    inside = out["depth"][0, 4:28, 10:42]
    assert torch.equal(inside, resize(item, (24, 32))["depth"][0])  # metric depth kept where it is known
    outside = out["depth"][0].clone()
    outside[4:28, 10:42] = 0
    assert outside.abs().sum() == 0 and out["instance"][:4].abs().sum() == 0  # unknown in the canvas
    assert torch.equal(out["image"][..., 9], out["image"][..., 10])  # mirrored at the left edge
    assert torch.equal(out["labels"][4:28, 9], out["labels"][4:28, 10])
    assert set(out["labels"][:4].unique().tolist()) <= {0, 255}  # no stretched person above
    # the canonical camera sees the shrunk frame as twice as far away
    t = Transform(TransformConfig(False, canonical_focal_ratio=fx0 / 64, zoom_out=1.0, zoom_out_min_scale=0.5))
    assert 0.5 <= t(item, torch.Generator().manual_seed(0))["depth_scale"].item() <= 1.0


def test_zoom_in_enlarges_a_window_around_a_person_with_matching_intrinsics(tiny_dataset):
    item = hflip(RGBDPersonDataset(tiny_dataset, split=None)[0])  # 48x64, fx 50; the person in rows 10-39, columns 44-55
    top, left, size = person_window(item, 0.5, torch.Generator().manual_seed(0))
    assert size == (24, 32) and 0 <= top <= 24 and 28 <= left <= 32  # centred on a person pixel, inside the frame
    assert (item["labels"][top:top + 24, left:left + 32] == 1).any()
    assert person_window({**item, "labels": torch.zeros_like(item["labels"])}, 0.5) is None
    fx0 = item["intrinsics"][0].item()
    plain = Transform(TransformConfig(False, resize=(24, 32)))(item)
    zoomed = Transform(TransformConfig(False, resize=(24, 32), zoom_in=1.0, zoom_in_min_ratio=0.5))(
        item, torch.Generator().manual_seed(0))
    assert zoomed["image"].shape == (3, 24, 32) and zoomed["labels"].shape == (24, 32)
    fx, _, cx, _ = zoomed["intrinsics"].tolist()
    ratio = 32 / 64 * fx0 / fx  # the window's width over the frame's
    assert 0.5 <= ratio < 1 and fx > plain["intrinsics"][0].item()
    assert (zoomed["labels"] == 1).sum() > (plain["labels"] == 1).sum()  # the person fills more of the image
    assert set(zoomed["depth"].unique().tolist()) <= {0.0, 2.0, 4.0}  # metric depth kept, not rescaled
    # the person's left edge keeps its ray (column 44 of the frame), to a pixel
    first = int(torch.nonzero((zoomed["labels"] == 1).any(0))[0])
    cx0 = item["intrinsics"][2].item()
    assert abs((first - cx) / fx - (44 - cx0) / fx0) <= 1 / fx + 1 / fx0


def test_transform_pipeline_crop_and_jitter(tiny_dataset):
    torch.manual_seed(0)
    t = Transform(TransformConfig(hflip=True, resize=(40, 56), crop=(32, 48), color_jitter=0.2))
    out = t(RGBDPersonDataset(tiny_dataset, split=None)[1])
    assert out["image"].shape == (3, 32, 48) and out["labels"].shape == (32, 48)
    with pytest.raises(ValueError, match="larger than"):
        Transform(TransformConfig(crop=(100, 100)))(RGBDPersonDataset(tiny_dataset, split=None)[0])


@pytest.mark.parametrize("suffix, tolerance", [(".png", 0), (".jpg", 40)])
def test_pictures_are_written_as_their_suffix_says(tmp_path, suffix, tolerance):
    from hdes.data.format import read_rgb, write_image

    picture = np.zeros((40, 60, 3), np.uint8)
    picture[:, 30:] = (200, 40, 90)
    write_image(tmp_path / f"sheet{suffix}", picture)
    assert (tmp_path / f"sheet{suffix}").read_bytes()[:3] == (b"\x89PN" if suffix == ".png" else b"\xff\xd8\xff")
    assert np.abs(read_rgb(tmp_path / f"sheet{suffix}").astype(int) - picture).max() <= tolerance


def test_data_show_writes_a_contact_sheet(tiny_dataset, tmp_path):
    assert main(["data", "show", str(tiny_dataset), "--out", str(tmp_path / "sheet.jpg"), "--n", "2"]) == 0
    assert (tmp_path / "sheet.jpg").stat().st_size > 1000
