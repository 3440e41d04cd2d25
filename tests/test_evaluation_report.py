"""Obstacle footprints of the top-down plots (sacfae.report.footprints)."""

import math

import numpy as np
import pytest

from sacfae.report import footprints


def _forest(*geoms):
    types, pos, rot, size = zip(*geoms)
    return {"geom_type": np.array(types), "geom_pos": np.array(pos, float),
            "geom_rot": np.array(rot, float), "geom_size": np.array(size, float)}


def _rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def _rot_y(angle):
    c, s = math.cos(angle), math.sin(angle)
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


I3 = np.eye(3).tolist()


def test_footprints_of_each_primitive():
    prints = footprints(_forest(
        (0, [0, 0, 0], I3, [0, 0, 1]),                          # ground plane: not drawn
        (-1, [0, 0, 0], I3, [0, 0, 0]),                         # padding: not drawn
        (5, [3, 4, 5], I3, [0.4, 5, 0]),                        # trunk: cylinder r 0.4, z 0..10
        (6, [0, 0, 1], _rot_z(math.pi / 4), [1, 1, 1]),         # box turned 45 degrees
        (3, [10, 0, 0.3], _rot_y(math.pi / 2), [0.3, 2, 0]),    # log lying along x
        (4, [-5, -5, 2], I3, [2, 1, 0.5]),                      # ellipsoid
        (2, [0, 9, 7], I3, [1.5, 0, 0]),                        # sphere
    ))
    assert len(prints) == 5
    trunk, box, log, ellipsoid, sphere = prints
    radii = np.linalg.norm(trunk[0] - [3, 4], axis=1)
    assert radii.max() == pytest.approx(0.4) and radii.min() > 0.39
    assert (trunk[1], trunk[2]) == pytest.approx((0.0, 10.0))
    # A unit box turned 45 degrees: a diamond with corners at distance sqrt(2) on the axes.
    assert np.abs(box[0]).max(0) == pytest.approx([math.sqrt(2)] * 2)
    assert len(box[0]) == 4
    assert (box[1], box[2]) == pytest.approx((0.0, 2.0))
    # The lying capsule reaches half-length + radius along x and its radius across.
    assert log[0][:, 0].min() == pytest.approx(10 - 2.3) and log[0][:, 0].max() == pytest.approx(10 + 2.3)
    assert np.abs(log[0][:, 1]).max() == pytest.approx(0.3)
    assert (log[1], log[2]) == pytest.approx((0.0, 0.6))
    assert ellipsoid[0].min(0) == pytest.approx([-7, -6]) and ellipsoid[0].max(0) == pytest.approx([-3, -4])
    assert (sphere[1], sphere[2]) == pytest.approx((5.5, 8.5))


def test_footprints_of_triangles():
    tri = np.array([[[0, 0, 0], [1, 0, 0.5], [0, 1, 1.0]]])
    forest = {**_forest((7, [0, 0, 0], I3, [0, 0, 0])), "triangles": tri}
    (poly, lo, hi), = footprints(forest)
    np.testing.assert_array_equal(poly, tri[0, :, :2])
    assert (lo, hi) == (0.0, 1.0)
