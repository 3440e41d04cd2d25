"""MuJoCo model -> the scene's geom arrays and world-frame triangles (used by ``Scene.from_mujoco``).

Poses are MuJoCo's own after ``mj_forward`` (``geom_xpos``, ``geom_xmat``). Geoms are selected as
``mj_ray`` selects them (MuJoCo 4, checked by running it): dropped when their group is masked
out by ``geomgroup`` (planes and height fields included) or when invisible (geom alpha 0 without
a material, or material alpha 0). Meshes become their ``mesh_vert``/``mesh_face`` triangles (the
rendered mesh, which ``mj_ray`` intersects), height fields the solid of
:func:`sacfae.envs.tessellate.hfield_triangles`; both are moved to the world frame with
``geom_xpos + R @ v``.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from .geometry import ANALYTIC_GEOMS, GeomType
from .tessellate import hfield_triangles

SUPPORTED = sorted(int(g) for g in (*ANALYTIC_GEOMS, GeomType.MESH, GeomType.HFIELD))


class UnsupportedGeomError(ValueError):
    """A geom of a type the Warp renderer does not draw (e.g. SDF); names the geom and its type."""


def load_model(item) -> mujoco.MjModel:
    """An ``MjModel`` from an ``MjModel``, MJCF text (starts with ``<``) or a path to an MJCF file."""
    if isinstance(item, mujoco.MjModel):
        return item
    if isinstance(item, (str, os.PathLike)):
        text = os.fspath(item)
        if text.lstrip().startswith("<"):
            return mujoco.MjModel.from_xml_string(text)
        if not os.path.isfile(text):
            raise FileNotFoundError(f"MJCF file not found: {text!r} (MJCF text must start with '<')")
        return mujoco.MjModel.from_xml_path(text)
    raise TypeError(f"model must be an MjModel, MJCF text, a path, or a list of those; got {type(item).__name__}")


def _geom_label(model: mujoco.MjModel, g: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
    return f"geom {g} ({name!r})" if name else f"geom {g} (unnamed)"


def extract_model_geoms(model: mujoco.MjModel, geomgroup=None) -> dict[str, np.ndarray]:
    """Kept analytic geoms (``geom_type (k,)``, ``geom_pos (k, 3)``, ``geom_rot (k, 3, 3)``,
    ``geom_size (k, 3)``, ``geom_rgba (k, 4)``) and ``triangles (T, 3, 3)`` of meshes/height fields."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    keep, tris = [], []
    for g in range(model.ngeom):
        group = min(mujoco.mjNGROUP - 1, max(0, int(model.geom_group[g])))
        if geomgroup is not None and not geomgroup[group]:
            continue
        mat = int(model.geom_matid[g])
        alpha = model.mat_rgba[mat, 3] if mat >= 0 else model.geom_rgba[g, 3]
        if alpha == 0:
            continue
        code = int(model.geom_type[g])
        pos = data.geom_xpos[g]
        rot = data.geom_xmat[g].reshape(3, 3)
        if code in ANALYTIC_GEOMS:
            keep.append(g)
        elif code == GeomType.MESH:
            mid = int(model.geom_dataid[g])
            v0, nv = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
            f0, nf = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
            verts = model.mesh_vert[v0:v0 + nv].astype(np.float64)
            faces = model.mesh_face[f0:f0 + nf]
            tris.append(pos + verts[faces] @ rot.T)
        elif code == GeomType.HFIELD:
            hid = int(model.geom_dataid[g])
            nrow, ncol = int(model.hfield_nrow[hid]), int(model.hfield_ncol[hid])
            adr = int(model.hfield_adr[hid])
            local = hfield_triangles(model.hfield_size[hid], nrow, ncol, model.hfield_data[adr:adr + nrow * ncol])
            tris.append(pos + local @ rot.T)
        else:
            accepted = ", ".join(mujoco.mjtGeom(c).name for c in SUPPORTED)
            raise UnsupportedGeomError(
                f"{_geom_label(model, g)} has type {mujoco.mjtGeom(code).name}, which the Warp renderer "
                f"does not draw; supported: {accepted}. Exclude it with geomgroup (its group is {group}).")
    idx = np.asarray(keep, dtype=np.int64)
    return {
        "geom_type": model.geom_type[idx].astype(np.int32),
        "geom_pos": data.geom_xpos[idx].astype(np.float32),
        "geom_rot": data.geom_xmat[idx].reshape(-1, 3, 3).astype(np.float32),
        "geom_size": model.geom_size[idx].astype(np.float32),
        "geom_rgba": model.geom_rgba[idx].astype(np.float32),
        "triangles": (np.concatenate(tris) if tris else np.zeros((0, 3, 3))).astype(np.float32),
    }
