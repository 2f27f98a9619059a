"""Evaluated mesh -> numpy arrays by bulk foreach_get, with no per-triangle Python work. On a
1M-triangle mesh (bpy 5.0) the attributes "position", ".corner_vert", "material_index" and
loop_triangle_polygons read in 1-8 ms each, the equivalent vertices / loops / loop_triangles
properties in 0.04-0.11 s, and a Python loop over the triangles takes 0.7 s."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable
    from collections.abc import Set as AbstractSet

    import bpy
    import numpy.typing as npt
    import vxpg_core

    from . import ExportReport
    from .materials import MaterialTable

GEOMETRY_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}
UNSUPPORTED_TYPES = {'VOLUME', 'CURVES', 'POINTCLOUD', 'GPENCIL', 'GREASEPENCIL'}


def mesh_key(obj: bpy.types.Object) -> tuple[str, int]:
    """Instances of the same evaluated data share one prototype."""
    data = obj.data
    if obj.type == 'MESH' and data is not None:
        return ('mesh', data.as_pointer())
    return ('obj', obj.as_pointer())


def _attr(mesh: bpy.types.Mesh, name: str, prop: str, dtype: npt.DTypeLike, count: int,
          width: int = 1) -> np.ndarray | None:
    a = mesh.attributes.get(name)
    if a is None:
        return None
    buf = np.empty(count * width, dtype=dtype)
    a.data.foreach_get(prop, buf)
    return buf


def mesh_arrays(mesh: bpy.types.Mesh, need_uvs: bool = False) -> dict[str, np.ndarray | None] | None:
    """Return dict of arrays for a bpy Mesh (evaluated). UVs cost ~0.06 s per 1M triangles, so
    they are exported only when a material reads them (texture_arrays)."""
    nv = len(mesh.vertices)
    ntri = len(mesh.loop_triangles)
    if nv == 0 or ntri == 0:
        return None
    P = _attr(mesh, "position", "vector", np.float32, nv, 3)
    if P is None:
        P = np.empty(nv * 3, np.float32)
        mesh.vertices.foreach_get("co", P)
    tri_loops = np.empty(ntri * 3, np.int32)
    mesh.loop_triangles.foreach_get("loops", tri_loops)
    corner_vert = _attr(mesh, ".corner_vert", "value", np.int32, len(mesh.loops))
    if corner_vert is None:  # internal attribute name may change: documented fallback
        corner_vert = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", corner_vert)
    tris = corner_vert[tri_loops].astype(np.uint32).reshape(-1, 3)
    tri_poly = np.empty(ntri, np.int32)
    if hasattr(mesh, "loop_triangle_polygons"):
        mesh.loop_triangle_polygons.foreach_get("value", tri_poly)
    else:
        mesh.loop_triangles.foreach_get("polygon_index", tri_poly)
    mi = _attr(mesh, "material_index", "value", np.int32, len(mesh.polygons))
    slots = mi[tri_poly].astype(np.int32) if mi is not None else None
    normals = corner_normals = None
    domain = getattr(mesh, "normals_domain", 'CORNER')
    if domain == 'POINT':
        normals = np.empty(nv * 3, np.float32)
        mesh.vertex_normals.foreach_get("vector", normals)
        normals = normals.reshape(-1, 3)
    elif domain == 'CORNER':
        cn = np.empty(len(mesh.loops) * 3, np.float32)
        mesh.corner_normals.foreach_get("vector", cn)
        corner_normals = cn.reshape(-1, 3)[tri_loops]
    # 'FACE': flat shading, the geometric normal is the shading normal.
    uvs = None
    if need_uvs and mesh.uv_layers.active is not None:
        uv = np.empty(len(mesh.loops) * 2, np.float32)
        mesh.uv_layers.active.uv.foreach_get("vector", uv)
        uvs = np.ascontiguousarray(uv.reshape(-1, 2)[tri_loops])
    return {"positions": P.reshape(-1, 3), "triangles": tris, "normals": normals,
            "corner_normals": corner_normals, "uvs": uvs, "material_slots": slots, "_tri_loops": tri_loops}


def _uv_layer(mesh: bpy.types.Mesh, name: str) -> bpy.types.MeshUVLoopLayer | None:
    layers = mesh.uv_layers
    if not name:  # Cycles' default UV: the active render layer
        return next((l for l in layers if l.active_render), layers.active)
    return layers.get(name)


def texture_arrays(mesh: bpy.types.Mesh, tri_loops: np.ndarray, positions: np.ndarray,
                   needs: tuple[AbstractSet[str], AbstractSet[str]], ids: Callable[[str], int], report: ExportReport,
                   obj_name: str) -> dict[str, Any]:
    """UV layers / tangents / texture space that the object's materials read (see MaterialTable)."""
    uv_names, tangent_names = needs
    n_loops = len(mesh.loops)
    uv_layers: list[tuple[int, np.ndarray]] = []
    tangents: list[tuple[int, np.ndarray]] = []
    for name in sorted(uv_names):
        layer = _uv_layer(mesh, name)
        if layer is None:
            report.warn(("uv", obj_name, name), f"VXPG: object '{obj_name}' has no UV map "
                        f"{repr(name) if name else '(active render)'}; its UVs are (0, 0)")
            continue
        uv = np.empty(n_loops * 2, np.float32)
        layer.uv.foreach_get("vector", uv)
        uv_layers.append((ids(name), np.ascontiguousarray(uv.reshape(-1, 2)[tri_loops])))
    for name in sorted(tangent_names):
        layer = _uv_layer(mesh, name)
        if layer is None:
            continue
        try:
            mesh.calc_tangents(uvmap=layer.name)
        except RuntimeError as e:  # n-gons: MikkTSpace needs triangles and quads
            report.warn(("tangent", obj_name), f"VXPG: object '{obj_name}': no tangents for normal maps ({e})")
            continue
        t = np.empty(n_loops * 3, np.float32)
        sign = np.empty(n_loops, np.float32)
        mesh.loops.foreach_get("tangent", t)
        mesh.loops.foreach_get("bitangent_sign", sign)
        ts = np.concatenate([t.reshape(-1, 3), sign.reshape(-1, 1)], axis=1)
        tangents.append((ids(name), np.ascontiguousarray(ts[tri_loops], dtype=np.float32)))
        mesh.free_tangents()
    # Generated coordinates span the texture space (Blender's auto texture space = bounds).
    if getattr(mesh, "use_auto_texspace", True) or not hasattr(mesh, "texspace_location"):
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        loc, size = (lo + hi) / 2, (hi - lo) / 2
        size = np.where(size > 0, size, 1.0)
    else:
        loc, size = np.array(mesh.texspace_location), np.array(mesh.texspace_size)
    texspace = [float(x) for x in (*loc, *size)]
    return {"uv_layers": uv_layers or None, "tangents": tangents or None, "texspace": texspace}


def export_mesh(scn: vxpg_core.Scene, obj: bpy.types.Object, report: ExportReport, replace: int | None = None,
                texture_inputs: tuple[tuple[AbstractSet[str], AbstractSet[str]], MaterialTable] | None = None
                ) -> int:
    """Add obj's evaluated geometry as a native mesh; returns its id or -1 when empty. With
    replace=id the data goes into that existing mesh slot instead (dynamic scenes).
    texture_inputs=((uv names, tangent names), MaterialTable) adds what its materials read."""
    if obj.type == 'MESH':
        me, owned = obj.data, False
    else:
        me, owned = obj.to_mesh(), True
    try:
        arrs = mesh_arrays(me) if me is not None else None
        if arrs is None:
            return -1
        tri_loops = arrs.pop("_tri_loops")
        if texture_inputs is not None:
            needs, mats = texture_inputs
            arrs.update(texture_arrays(me, tri_loops, arrs["positions"], needs, mats.uv_layer_id, report, obj.name))
        if replace is not None:
            scn.replace_mesh(replace, **arrs)
            return replace
        return scn.add_mesh(**arrs)
    finally:
        if owned:
            obj.to_mesh_clear()
