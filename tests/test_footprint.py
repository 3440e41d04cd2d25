"""envs/footprint.py: the vertical shadows of geoms used by every top-down plot."""

import numpy as np

from sacfae.envs.footprint import footprints
from sacfae.envs.geometry import GEOM_NONE, GeomType


def _one(kind, pos, size, rot):
    return {"geom_type": np.array([int(kind)]), "geom_pos": np.array([pos], float),
            "geom_rot": np.array([rot], float), "geom_size": np.array([size], float)}


def test_shadows_of_a_rotated_box_a_lying_capsule_and_a_yawed_ellipsoid():
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    yaw45 = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    (poly, lo, hi), = footprints(_one(GeomType.BOX, [1.0, 2.0, 0.5], [1.0, 1.0, 0.5], yaw45))
    np.testing.assert_allclose(np.abs(poly[:, 0] - 1.0).max(), np.sqrt(2), atol=1e-9)  # half-diagonal
    assert (lo, hi) == (0.0, 1.0)
    lie = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # capsule axis along x
    (poly, lo, hi), = footprints(_one(GeomType.CAPSULE, [0, 0, 0.3], [0.3, 2.0, 0.0], lie))
    np.testing.assert_allclose([poly[:, 0].max(), poly[:, 1].max()], [2.3, 0.3], atol=1e-9)
    np.testing.assert_allclose([lo, hi], [0.0, 0.6], atol=1e-9)
    (poly, _, _), = footprints(_one(GeomType.ELLIPSOID, [0, 0, 0], [2.0, 1.0, 0.5], yaw45))
    radius = np.linalg.norm(poly, axis=1)
    assert 1.9 < radius.max() <= 2.0 + 1e-9 and 1.0 - 1e-9 <= radius.min() < 1.1


def test_padding_and_planes_have_no_footprint_triangles_do():
    forest = _one(GeomType.PLANE, [0, 0, 0], [0, 0, 1], np.eye(3))
    forest = {k: np.concatenate([v, _one(GEOM_NONE, [0, 0, 0], [0, 0, 0], np.eye(3))[k]]) for k, v in forest.items()}
    assert footprints(forest) == []
    forest["triangles"] = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 2]]], float)
    (poly, lo, hi), = footprints(forest)
    assert poly.shape == (3, 2) and (lo, hi) == (0.0, 2.0)
