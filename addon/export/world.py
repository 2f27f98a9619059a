"""World -> the native world light: a constant colour x strength, or an HDRI.

Translated node set-ups (anything else keeps a warning and a constant colour):
  World Output <- Background(Color <- constant | RGB node | Environment Texture, Strength constant)
  Environment Texture(Equirectangular, Linear / Closest; Cubic and Smart fall back to Linear)
      Vector <- unconnected | Texture Coordinate.Generated | Mapping <- (Texture Coordinate | -)
  Mapping: its rotation (Euler XYZ, composed Rz Ry Rx as Blender does) becomes the native
  world->map rotation (inverted for the Texture type); a uniform scale only changes the length of
  the lookup direction (a negative one mirrors it); location and non-uniform scale are ignored
  with a warning.
  Sky Texture: approximated by the world's viewport colour (a constant), with a warning: the sky
  models are not evaluated here, and Python cannot bake a world without a render (which an
  export running inside a render cannot start).
  Environment Texture, Mirror Ball projection: approximated by the image's average colour.
"""
from __future__ import annotations

import math
import subprocess
from typing import TYPE_CHECKING

import numpy as np

from .images import ImageCache, interpolates_srgb_codes, linear_to_srgb

if TYPE_CHECKING:
    import bpy
    import vxpg_core

    from . import ExportReport


def _link_source(socket: bpy.types.NodeSocket) -> tuple[bpy.types.Node, bpy.types.NodeSocket] | None:
    """(node, output socket) feeding an input socket through reroutes, or None when unconnected
    (a muted link counts as no link, as in Blender)."""
    while socket.is_linked:
        link = socket.links[0]
        if getattr(link, "is_muted", False) or not getattr(link, "is_valid", True):
            return None
        node = link.from_node
        if node.bl_idname == 'NodeReroute':
            socket = node.inputs[0]
            continue
        return node, link.from_socket
    return None


def euler_xyz_matrix(rx: float, ry: float, rz: float) -> np.ndarray:
    """Blender's Euler XYZ rotation matrix: X applied first, then Y, then Z (R = Rz Ry Rx)."""
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _socket_value(node: bpy.types.Node, name: str, report: ExportReport, wname: str) -> float | tuple[float, ...]:
    """The unconnected value of an input (a warning if something is connected to it)."""
    sock = node.inputs[name]
    if _link_source(sock) is not None:
        report.warn(("world_link", wname, node.name, name),
                    f"VXPG: world '{wname}': the {name} input of '{node.name}' is connected; "
                    "only its unconnected value is used")
    v = sock.default_value
    return tuple(v) if hasattr(v, "__len__") else v


def _mapping_rotation(node: bpy.types.Node, report: ExportReport, wname: str) -> np.ndarray:
    """world -> map rotation of a Mapping node applied to the lookup direction."""
    vtype = node.vector_type
    rot = _socket_value(node, "Rotation", report, wname)
    R = euler_xyz_matrix(*rot)
    scale = np.array(_socket_value(node, "Scale", report, wname), dtype=np.float64)
    if vtype in ('POINT', 'TEXTURE'):
        loc = _socket_value(node, "Location", report, wname)
        if any(abs(x) > 1e-6 for x in loc):
            report.warn(("world_loc", wname), f"VXPG: world '{wname}': the Mapping location is ignored "
                        "(the environment is looked up by direction only)")
    if np.any(np.abs(scale - scale[0]) > 1e-6 * max(1.0, abs(scale[0]))) or not np.all(scale != 0):
        report.warn(("world_scale", wname), f"VXPG: world '{wname}': a non-uniform or zero Mapping scale is "
                    "not supported; the scale is ignored")
        sign = 1.0
    else:
        sign = 1.0 if scale[0] > 0 else -1.0  # a uniform scale only changes the length (or mirrors)
    # POINT / VECTOR / NORMAL: rotate after scaling; TEXTURE: the inverse transform.
    M = R.T if vtype == 'TEXTURE' else R
    return sign * M


def _vector_rotation(env: bpy.types.ShaderNodeTexEnvironment, report: ExportReport, wname: str) -> np.ndarray:
    """world -> map rotation for the Environment Texture's Vector input."""
    src = _link_source(env.inputs["Vector"])
    if src is None:
        return np.eye(3)
    node, out = src
    if node.bl_idname == 'ShaderNodeTexCoord':
        if out.name != "Generated":
            report.warn(("world_coord", wname), f"VXPG: world '{wname}': Texture Coordinate '{out.name}' is "
                        "not supported for the environment; using Generated (the view direction)")
        return np.eye(3)
    if node.bl_idname == 'ShaderNodeMapping':
        inner = _link_source(node.inputs["Vector"])
        if inner is None:
            report.warn(("world_coord", wname), f"VXPG: world '{wname}': the Mapping node has no Vector "
                        "input; using Generated (the view direction)")
        elif inner[0].bl_idname != 'ShaderNodeTexCoord' or inner[1].name != "Generated":
            report.warn(("world_coord", wname), f"VXPG: world '{wname}': Mapping input '{inner[0].name}' is "
                        "not supported; using Generated (the view direction)")
        return _mapping_rotation(node, report, wname)
    report.warn(("world_coord", wname), f"VXPG: world '{wname}': node '{node.name}' on the environment "
                "vector is not supported; using Generated (the view direction)")
    return np.eye(3)


def _export_environment(scn: vxpg_core.Scene, env: bpy.types.ShaderNodeTexEnvironment, strength: float,
                        report: ExportReport, images: ImageCache, wname: str) -> None:
    image = env.image
    if image is None:
        report.warn(("world_noimage", wname), f"VXPG: world '{wname}': Environment Texture '{env.name}' has no "
                    "image; using magenta like Cycles")
        scn.set_world([strength, 0.0, strength])
        return
    px = images.get(image)
    if env.projection != 'EQUIRECTANGULAR':
        avg = px[..., :3].reshape(-1, 3).mean(axis=0)
        report.warn(("world_proj", wname), f"VXPG: world '{wname}': {env.projection.replace('_', ' ').lower()} "
                    "projection is not supported; approximated by the image's average colour")
        scn.set_world([float(c) * strength for c in avg])
        return
    interp = env.interpolation
    if interp not in ('Linear', 'Closest'):
        report.warn(("world_interp", wname), f"VXPG: world '{wname}': {interp} interpolation is not supported; "
                    "using Linear")
        interp = 'Linear'
    R = _vector_rotation(env, report, wname)
    if interpolates_srgb_codes(image.colorspace_settings):  # hand over the sRGB codes
        scn.set_world_texture(linear_to_srgb(px[..., :3]), R.tolist(), float(strength), interp, srgb_encoded=True)
        return
    scn.set_world_texture(np.ascontiguousarray(px, dtype=np.float32), R.tolist(), float(strength), interp)


def _bake(scn: vxpg_core.Scene, w: bpy.types.World, report: ExportReport, what: str,
          cancel: vxpg_core.CancelFlag | None = None) -> bool:
    """Bake the whole world through Cycles (world_bake.py); False if that failed."""
    from .world_bake import BAKE_SIZE, bake_world
    try:
        px = bake_world(w, cancel=cancel)
    except (RuntimeError, OSError, subprocess.SubprocessError) as e:
        report.warn("world-bake", f"VXPG: world '{w.name}': baking {what} failed ({e}); approximating it")
        return False
    scn.set_world_texture(np.ascontiguousarray(px), np.eye(3).tolist(), 1.0, 'Linear')
    report.warn("world-baked", f"VXPG: world '{w.name}': {what} was baked through Cycles to a "
                f"{BAKE_SIZE[0]}x{BAKE_SIZE[1]} environment map")
    return True


def export_world(scn: vxpg_core.Scene, scene: bpy.types.Scene, report: ExportReport, images: ImageCache | None = None,
                 bake: bool = False, cancel: vxpg_core.CancelFlag | None = None) -> None:
    """images: the export's ImageCache (a private one when not given). bake: world shaders that
    are not translated (Sky Texture, other nodes) are baked through Cycles (final renders; the
    viewport approximates them instead, a bake takes seconds). cancel: a CancelFlag that stops
    the bake (raising Cancelled)."""
    if images is None:
        images = ImageCache(report)
    w = scene.world
    if w is None:
        scn.set_world([0.0, 0.0, 0.0])
        return
    color = tuple(w.color)[:3]
    tree = getattr(w, "node_tree", None)
    if tree is not None and getattr(w, "use_nodes", True):
        out = next((n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputWorld' and n.is_active_output), None)
        if out is None:
            out = next((n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputWorld'), None)
        color = (0.0, 0.0, 0.0)
        src = _link_source(out.inputs["Surface"]) if out is not None else None
        if src is not None:
            node = src[0]
            if node.bl_idname == 'ShaderNodeBackground':
                c_in = node.inputs["Color"]
                strength = float(_socket_value(node, "Strength", report, w.name))
                c_src = _link_source(c_in)
                base = tuple(c_in.default_value)[:3]
                if c_src is not None:
                    cnode, csock = c_src
                    if cnode.bl_idname == 'ShaderNodeTexEnvironment' and csock.name == "Color":
                        _export_environment(scn, cnode, strength, report, images, w.name)
                        return
                    if cnode.bl_idname == 'ShaderNodeRGB':
                        base = tuple(csock.default_value)[:3]
                    elif bake and _bake(scn, w, report, f"'{cnode.name}' ({cnode.bl_idname})", cancel):
                        return
                    elif cnode.bl_idname == 'ShaderNodeTexSky':
                        report.warn("world", f"VXPG: world '{w.name}': Sky Texture is approximated by the world's "
                                    "viewport colour (a constant background) in the viewport; final renders "
                                    "bake it")
                        base = tuple(w.color)[:3]
                    else:
                        report.warn("world", f"VXPG: world '{w.name}': '{cnode.name}' on the Background colour is "
                                    "not supported; using its unconnected colour")
                color = tuple(x * strength for x in base)
            elif bake and _bake(scn, w, report, f"the '{node.name}' shader", cancel):
                return
            else:
                report.warn("world", f"VXPG: world '{w.name}': node '{node.name}' is not supported; "
                            "using the world viewport colour")
                color = tuple(w.color)[:3]
    scn.set_world([float(c) for c in color])
