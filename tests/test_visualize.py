import numpy as np
import pytest

from hdes.visualize import DEPTH_COLOURS, INSTANCE_COLOURS, annotate, colorize_depth, overlay_instances


def test_colorize_depth_near_red_far_blue_invalid_black():
    depth = np.array([[0.0, np.nan, -1.0, 0.5, 8.0, 10.0, 99.0]], np.float32)
    rgb = colorize_depth(depth, max_depth_m=10.0)
    assert rgb.shape == (1, 7, 3) and rgb.dtype == np.uint8
    assert (rgb[0, :3] == 0).all()  # unknown, NaN, negative
    near, far = rgb[0, 3].astype(int), rgb[0, 4].astype(int)
    assert near[0] > near[2] and far[2] > far[0]
    assert (rgb[0, 6] == rgb[0, 5]).all() and (rgb[0, 5] == DEPTH_COLOURS[1]).all()  # beyond the range: farthest


@pytest.mark.parametrize("scale", [1, 4])
def test_overlay_blends_people_only_at_any_instance_resolution(scale):
    rgb = np.full((8, 8, 3), 100, np.uint8)
    instance = np.zeros((8 // scale, 8 // scale), np.uint8)
    instance[0, 0] = 1
    instance[-1, -1] = 255
    out = overlay_instances(rgb, instance)
    assert out.shape == rgb.shape and (rgb == 100).all()  # the input is untouched
    person, ignore = out[:scale, :scale], out[-scale:, -scale:]
    assert (np.abs(person.astype(int) - (100 + INSTANCE_COLOURS[1].astype(int)) / 2) <= 1).all()
    assert (np.abs(ignore.astype(int) - 114) <= 1).all()  # grey: (100 + 128) / 2
    assert (out[scale:-scale] == 100).all()


def test_annotate_colours_people_by_track_and_never_grey():
    class Person:
        id, bbox, too_close, distance_m, time_to_contact_s, radial_velocity_mps = 1, (0, 0, 4, 4), False, 2.0, None, 0.0
        track_id = 255  # a long run's track id must not read as "ignore"
    rgb = np.zeros((8, 8, 3), np.uint8)
    instances = np.zeros((4, 4), np.int32)
    instances[:2, :2] = 1
    panel = annotate(rgb, np.full((4, 4), 2.0, np.float32), instances, [Person()])
    assert panel.shape == (8, 16, 3)
    colour = INSTANCE_COLOURS[(255 - 1) % (len(INSTANCE_COLOURS) - 1) + 1].astype(int) / 2
    assert (np.abs(panel[2, 2].astype(int) - colour) <= 1).all()
