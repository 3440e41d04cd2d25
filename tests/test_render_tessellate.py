"""Tessellated primitives (the mesh baseline's geometry) render like the analytic ones, up to facets."""

import pytest
import torch

from sacfae.envs import DepthCamera, Scene
from sacfae.envs.geometry import quat_to_matrix
from sacfae.envs.tessellate import primitive_triangles


@pytest.mark.parametrize("code,size", [(2, (0.8, 0, 0)), (3, (0.4, 0.7, 0)), (4, (0.4, 0.9, 0.6)),
                                       (5, (0.5, 0.8, 0)), (6, (0.4, 0.6, 0.5))])
def test_tessellated_geom_matches_analytic(code, size):
    rot = quat_to_matrix(torch.nn.functional.normalize(torch.tensor([0.9, 0.2, -0.3, 0.25]), dim=0))
    types = torch.tensor([[code]], dtype=torch.int32)
    pos, rot, size = torch.tensor([[[2.5, 0.3, 1.0]]]), rot[None, None], torch.tensor([[size]])
    analytic = Scene.from_geoms(types, pos, rot, size)
    tris, owner = primitive_triangles(types[0], pos[0], rot[0], size[0], segments=32)
    assert tris.shape[0] > 0 and (owner == 0).all()
    meshed = Scene.from_geoms(torch.full((1, 1), -1, dtype=torch.int32), pos, rot, size, triangles=[tris])
    cam_pos, cam_quat = torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[1.0, 0.0, 0.0, 0.0]])
    a = DepthCamera(analytic).render(cam_pos, cam_quat)[0]
    m = DepthCamera(meshed).render(cam_pos, cam_quat)[0]
    hit_a, hit_m = a < 15, m < 15
    assert hit_a.sum() > 200
    # Inscribed facets: the mesh is never nearer, and off by about the facet sagitta
    # r (1 - cos(pi / 32)) ~ 0.5 % of r, more only for grazing rays near the silhouette.
    both = hit_a & hit_m
    assert (hit_a != hit_m).sum() < 0.03 * hit_a.sum()  # silhouette pixels only
    rel = (m[both] - a[both]) / a[both]
    assert (rel > -1e-4).all()
    assert rel.median() < 0.005 and torch.quantile(rel, 0.9) < 0.01 and rel.max() < 0.1
