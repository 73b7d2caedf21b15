"""Importers on tiny raw trees written in each dataset's own layout, and the Mask R-CNN labeller."""

import numpy as np
import pytest
import torch
from PIL import Image

from hdes.cli import main
from hdes.data.format import frame_paths, read_depth_m, read_index, read_mask, read_split


def _save(path, array):
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(array).save(path)


def _scene(h, w, scale_mm_per_unit, rng):
    depth_m = np.full((h, w), 3.0)
    depth_m[5:15, 5:12] = 1.5
    depth_m[0, :] = 0
    raw = np.rint(depth_m * 1000 / scale_mm_per_unit).astype(np.uint16)
    return (rng.random((h, w, 3)) * 255).astype(np.uint8), raw


def write_cad_tree(root, scale, size):
    rng = np.random.default_rng(0)
    for sequence in ("0510175411", "0510175431", "0510175554"):
        for n in (1, 2):
            rgb, depth = _scene(*size, scale, rng)
            _save(root / "data1" / sequence / f"RGB_{n}.png", rgb)
            _save(root / "data1" / sequence / f"Depth_{n}.png", depth)
        (root / "data1" / sequence / "activityLabel.txt").write_text("x")


def write_epfl_tree(root):
    rng = np.random.default_rng(1)
    for sequence in ("epfl_lab/20140804_160621_00", "epfl_corridor/20141008_141323_00"):
        for n in range(3):
            rgb, depth = _scene(24, 32, 1.0, rng)
            _save(root / sequence / f"rgb{n:06d}.png", rgb)
            _save(root / sequence / f"depth{n:06d}.png", depth)


@pytest.mark.parametrize("dataset, scale, size", [("cad60", 1.0, (24, 32)), ("cad120", 0.1, (48, 64))])
def test_cad_importers(tmp_path, dataset, scale, size):
    raw, out = tmp_path / "raw", tmp_path / "out"
    write_cad_tree(raw, scale, size)
    assert main(["data", "import", dataset, str(raw), "--out", str(out)]) == 0
    records = read_index(out)
    assert len(records) == 6 and len({r.sequence for r in records}) == 3
    depth = read_depth_m(frame_paths(out, records[0].frame)["depth"])
    assert depth[10, 8] == pytest.approx(1.5) and depth[20, 20] == pytest.approx(3.0) and depth[0, 0] == 0
    assert (read_mask(frame_paths(out, records[0].frame)["mask"]) == 255).all()  # no masks yet
    f = {"cad60": 259.0, "cad120": 525.0}[dataset] * size[1] / {"cad60": 320, "cad120": 640}[dataset]
    assert records[0].intrinsics.fx == pytest.approx(f)
    train, test = set(read_split(out, "train")), set(read_split(out, "test"))
    seq = {r.frame: r.sequence for r in records}
    assert test and not {seq[f] for f in train} & {seq[f] for f in test}
    assert main(["data", "check", str(out)]) == 0


def test_wrong_depth_scale_is_refused(tmp_path, capsys):
    raw = tmp_path / "raw"
    write_cad_tree(raw, 0.1, (24, 32))  # CAD-120 style values imported as CAD-60 (1 mm/unit)
    assert main(["data", "import", "cad60", str(raw), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Depth_1.png: depth reaches 30.0 m" in err and "try --depth-scale 0.1" in err


def test_epfl_importer_pairs_by_frame_number(tmp_path):
    raw, out = tmp_path / "raw", tmp_path / "out"
    write_epfl_tree(raw)
    assert main(["data", "import", "epfl", str(raw), "--out", str(out), "--split-by", "frame"]) == 0
    records = read_index(out)
    assert len(records) == 6
    assert {r.sequence for r in records} == {"epfl/epfl_lab/20140804_160621_00", "epfl/epfl_corridor/20141008_141323_00"}
    assert all(r.extra["source"].split("/")[-1].startswith("rgb") for r in records)


def test_released_layout_keeps_its_split_and_labels(tmp_path):
    raw, out = tmp_path / "raw", tmp_path / "out"
    rng = np.random.default_rng(2)
    for split, names in (("Train", ["a", "b", "c"]), ("Test", ["d"])):
        for name in names:
            rgb, depth = _scene(24, 32, 1.0, rng)
            labels = np.zeros((24, 32), np.uint8)
            labels[5:15, 5:12] = 1
            labels[20:, :4] = 7  # another COCO class: background for us
            _save(raw / split / "RGB" / f"{name}.png", rgb)
            _save(raw / split / "Depth" / f"{name}.png", depth)
            _save(raw / split / "Semantic_label" / f"{name}.png", labels)
    assert main(["data", "import", "released", str(raw), "--out", str(out)]) == 0
    assert len(read_split(out, "train")) == 3 and len(read_split(out, "test")) == 1
    mask = read_mask(frame_paths(out, read_split(out, "test")[0])["mask"])
    assert mask.sum() == 70 and set(np.unique(mask)) == {0, 1}


def test_maskrcnn_labeller_end_to_end_with_random_weights(tmp_path, capsys):
    from torchvision.models.detection import maskrcnn_resnet50_fpn

    raw, out = tmp_path / "raw", tmp_path / "out"
    write_cad_tree(raw, 1.0, (24, 32))
    assert main(["data", "import", "cad60", str(raw), "--out", str(out)]) == 0
    torch.manual_seed(0)
    model = maskrcnn_resnet50_fpn(weights=None, weights_backbone=None, num_classes=91)
    with torch.no_grad():  # random weights, biased so that every proposal is a confident person with a full mask
        model.roi_heads.box_predictor.cls_score.bias[1] = 20.0
        model.roi_heads.mask_predictor.mask_fcn_logits.bias[1] = 20.0
    weights = tmp_path / "maskrcnn_random.pth"
    torch.save(model.state_dict(), weights)
    assert main(["data", "label", str(out), "--weights", str(weights), "--min-size", "64"]) == 0
    records = read_index(out)
    assert all(len(r.people) >= 1 for r in records)
    for record in records:
        assert record.extra["masks"] == "maskrcnn" and record.people is not None
        mask = read_mask(frame_paths(out, record.frame)["mask"])
        assert not (mask == 255).any()
        assert {p.id for p in record.people} <= set(np.unique(mask).tolist())
    assert main(["data", "check", str(out)]) == 0


def test_labeller_without_weights_says_where_to_put_them(tmp_path, capsys, monkeypatch):
    raw, out = tmp_path / "raw", tmp_path / "out"
    write_cad_tree(raw, 1.0, (24, 32))
    main(["data", "import", "cad60", str(raw), "--out", str(out)])
    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path / "hub"))
    assert main(["data", "label", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no Mask R-CNN weights" in err and "maskrcnn_resnet50_fpn_coco-bf2d0c1e.pth" in err
    assert str(tmp_path / "hub" / "checkpoints") in err
