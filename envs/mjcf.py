"""Geom tensors -> MJCF text, so that a generated forest opens in MuJoCo's viewer (docs/DESIGN.md §4).

:func:`geoms_to_mjcf` writes ONE env of the scene contract (``envs/__init__``) as a standalone
MJCF model: every enabled geom becomes a static ``<geom>`` of the world body at the same world
pose (orientation written as a ``quat`` converted from the rotation matrix) with the same MuJoCo
size, so ``MjModel.from_xml_string`` + ``mj_forward`` reproduce ``geom_xpos`` / ``geom_xmat`` /
``geom_size``. ``GEOM_NONE`` slots are skipped. Optional world-frame triangles become one mesh
asset. A skybox, lights, a checker ground material (used by planes) and an overview camera make
the viewer show the scene nicely.

Usage::

    forest = generate_forest(1, ForestConfig(), torch.Generator().manual_seed(0))
    xml = geoms_to_mjcf(*(forest[k][0] for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")),
                        geom_rgba=forest["geom_rgba"][0])
    # python -m mujoco.viewer --mjcf=forest.xml
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
import torch

from .geometry import GEOM_NONE, GeomType, matrix_to_quat

# Primitive types that MJCF describes by ``size`` alone (meshes come in through ``triangles``).
_WRITABLE = {
    int(GeomType.PLANE): "plane",
    int(GeomType.SPHERE): "sphere",
    int(GeomType.CAPSULE): "capsule",
    int(GeomType.ELLIPSOID): "ellipsoid",
    int(GeomType.CYLINDER): "cylinder",
    int(GeomType.BOX): "box",
}
_SIZE_COUNT = {"plane": 3, "sphere": 1, "capsule": 2, "ellipsoid": 3, "cylinder": 2, "box": 3}

_HEADER = """\
  <compiler angle="radian"/>
  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="500"/>
    <quality shadowsize="4096"/>
    <global offwidth="1280" offheight="960"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.72 0.92" rgb2="0.95 0.97 1.0"
             width="512" height="512"/>
    <texture name="ground_checker" type="2d" builtin="checker" rgb1="0.33 0.40 0.24" rgb2="0.38 0.45 0.28"
             width="512" height="512" mark="edge" markrgb="0.30 0.36 0.22"/>
    <material name="ground" texture="ground_checker" texrepeat="1 1" texuniform="true" reflectance="0"/>
"""


def _numpy(name: str, value, shape_tail: tuple[int, ...], dtype) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().to("cpu").numpy()
    array = np.asarray(value, dtype=dtype)
    if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
        expected = ", ".join(["G", *map(str, shape_tail)])
        raise ValueError(f"{name} must have shape ({expected}) for one env, got {array.shape}")
    return array


def _fmt(values) -> str:
    return " ".join(format(float(v), ".9g") for v in values)


def geoms_to_mjcf(
    geom_type,
    geom_pos,
    geom_rot,
    geom_size,
    geom_rgba=None,
    triangles: tuple | None = None,
    name: str = "forest",
) -> str:
    """MJCF text of one env's geoms (tensors or arrays of shape ``(G, ...)``).

    Args:
        geom_type: ``(G,)`` ``mujoco.mjtGeom`` codes; ``GEOM_NONE`` (-1) slots are skipped.
            Supported: plane, sphere, capsule, ellipsoid, cylinder, box.
        geom_pos: ``(G, 3)`` world positions.
        geom_rot: ``(G, 3, 3)`` world-from-geom rotation matrices.
        geom_size: ``(G, 3)`` MuJoCo sizes (only the entries a type uses are written).
        geom_rgba: optional ``(G, 4)`` colours; planes use the ground material instead.
        triangles: optional ``(vertices (V, 3), faces (F, 3))`` in the world frame, written as
            one mesh asset and one mesh geom (MuJoCo re-centres the vertices, not the surface).
        name: the model name.

    Raises:
        ValueError: on a shape mismatch, an unsupported geom type, a non-positive size or
            non-finite values, naming the geom and what is accepted.
    """
    types = _numpy("geom_type", geom_type, (), np.int64)
    num = types.shape[0]
    pos = _numpy("geom_pos", geom_pos, (3,), np.float64)
    rot = _numpy("geom_rot", geom_rot, (3, 3), np.float64)
    size = _numpy("geom_size", geom_size, (3,), np.float64)
    rgba = None if geom_rgba is None else _numpy("geom_rgba", geom_rgba, (4,), np.float64)
    for label, array in (("geom_pos", pos), ("geom_rot", rot), ("geom_size", size), ("geom_rgba", rgba)):
        if array is not None and array.shape[0] != num:
            raise ValueError(f"{label} has {array.shape[0]} geoms but geom_type has {num}")
    quat = matrix_to_quat(torch.from_numpy(rot)).numpy()

    lines = [f"<mujoco model={quoteattr(name)}>", _HEADER.rstrip("\n")]
    mesh_geom = None
    if triangles is not None:
        vertices, faces = triangles
        vertices = _numpy("triangles vertices", vertices, (3,), np.float64)
        faces = _numpy("triangles faces", faces, (3,), np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= vertices.shape[0]):
            raise ValueError(f"triangle faces index vertices 0..{vertices.shape[0] - 1}, got "
                             f"range {faces.min()}..{faces.max()}")
        lines.append(f'    <mesh name="{name}_mesh" vertex="{_fmt(vertices.ravel())}" face="{_fmt(faces.ravel())}"/>')
        mesh_geom = f'    <geom name="{name}_mesh" type="mesh" mesh="{name}_mesh" rgba="0.45 0.42 0.36 1"/>'
    # Frame the viewer's default camera and the overview camera on the geoms' bounding box.
    solid = (types != GEOM_NONE) & (types != int(GeomType.PLANE))
    points = pos[solid] if solid.any() else np.zeros((1, 3))
    if triangles is not None and len(vertices):
        points = np.concatenate([points, vertices])
    low, high = points.min(axis=0), points.max(axis=0)
    centre, extent = 0.5 * (low + high), max(0.5 * float(np.linalg.norm(high - low)), 1.0)
    # The overview camera looks along (0.5, 0.5, -0.707); 2.4 extents fit MuJoCo's 45-degree fovy.
    eye = centre + 2.4 * extent * np.array([-0.5, -0.5, 0.70710678])
    lines += ["  </asset>", f'  <statistic center="{_fmt(centre)}" extent="{extent:.6g}"/>', "  <worldbody>",
              '    <light name="sun" directional="true" pos="0 0 50" dir="-0.3 -0.2 -1" diffuse="0.8 0.8 0.75"'
              ' specular="0.1 0.1 0.1" castshadow="true"/>',
              f'    <camera name="overview" pos="{_fmt(eye)}" xyaxes="1 -1 0 0.5 0.5 0.707"/>']

    for g in range(num):
        code = int(types[g])
        if code == GEOM_NONE:
            continue
        if code not in _WRITABLE:
            accepted = ", ".join(f"{c} ({n})" for c, n in _WRITABLE.items())
            raise ValueError(f"geom {g} has type {code}, which geoms_to_mjcf cannot write from a size alone; "
                             f"accepted: {accepted}, or {GEOM_NONE} (GEOM_NONE); pass meshes as triangles")
        kind = _WRITABLE[code]
        used = size[g, : _SIZE_COUNT[kind]]
        values = np.concatenate([pos[g], quat[g], used, rot[g].ravel()])
        if not np.isfinite(values).all():
            raise ValueError(f"geom {g} ({kind}) has non-finite pose or size: pos={pos[g]}, size={size[g]}")
        if kind == "plane":
            if (used[:2] < 0).any() or used[2] <= 0:
                raise ValueError(f"plane geom {g} needs half sizes >= 0 (0 = infinite) and a grid > 0, got {used}")
        elif (used <= 0).any():
            raise ValueError(f"{kind} geom {g} needs positive sizes, got {used}")
        attrs = [f'name="{kind}_{g}"', f'type="{kind}"', f'pos="{_fmt(pos[g])}"', f'quat="{_fmt(quat[g])}"',
                 f'size="{_fmt(used)}"']
        if kind == "plane":
            attrs.append('material="ground"')
        elif rgba is not None:
            attrs.append(f'rgba="{_fmt(rgba[g])}"')
        lines.append(f"    <geom {' '.join(attrs)}/>")
    if mesh_geom is not None:
        lines.append(mesh_geom)
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)
