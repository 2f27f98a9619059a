"""Blender lights -> native lights in Cycles' units (see README "Light units")."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from mathutils import Vector

from . import transforms

if TYPE_CHECKING:
    import bpy
    import vxpg_core
    from mathutils import Matrix

    from . import ExportReport


def _strength(light: bpy.types.Light) -> Vector:
    s = light.energy * 2.0 ** getattr(light, "exposure", 0.0)
    c = Vector(light.color)
    if getattr(light, "use_temperature", False):
        c = Vector([a * b for a, b in zip(c, light.temperature_color)]) if hasattr(light, "temperature_color") else c
    return c * s


def _has_custom_nodes(light: bpy.types.Light) -> bool:
    """True if the light's node tree does more than the default Emission(1, 1)."""
    tree = light.node_tree if getattr(light, "use_nodes", False) else None
    if tree is None:
        return False
    for n in tree.nodes:
        if n.bl_idname == 'ShaderNodeOutputLight':
            continue
        if n.bl_idname != 'ShaderNodeEmission':
            return True
        if n.inputs["Strength"].default_value != 1.0 or tuple(n.inputs["Color"].default_value)[:3] != (1, 1, 1) \
                or any(i.is_linked for i in n.inputs):
            return True
    return False


def export_light(scn: vxpg_core.Scene, obj: bpy.types.Object, matrix_world: Matrix, report: ExportReport) -> bool:
    light = obj.data
    m = matrix_world
    if not transforms.usable(m):
        report.warn(("xf", obj.name), f"VXPG: light '{obj.name}' has a non-finite transform (skipped)")
        return False
    pos = m.translation
    x_axis = m.col[0].xyz
    y_axis = m.col[1].xyz
    z_axis = m.col[2].xyz
    down = -z_axis.normalized()
    strength = _strength(light)
    if not all(math.isfinite(v) for v in strength) or max(strength) <= 0:
        return False
    d: dict[str, Any] = {"pos": tuple(pos), "n": tuple(down),
                         "visible_camera": bool(getattr(obj, "visible_camera", True))}
    t = light.type
    if t in ('POINT', 'SPOT'):
        r = max(0.0, light.shadow_soft_size)
        d["type"] = t
        d["radius"] = r
        # Flux P over a sphere of radius r: L = P / (4 pi^2 r^2); intensity P / (4 pi) when r = 0.
        f = 1.0 / (4 * math.pi * math.pi * r * r) if r > 0 else 1.0 / (4 * math.pi)
        d["L"] = tuple(strength * f)
        if t == 'SPOT':
            cos_half = math.cos(light.spot_size / 2)
            d["spot_cos"] = cos_half
            d["spot_smooth"] = (1 - cos_half) * light.spot_blend
    elif t == 'SUN':
        half = light.angle / 2
        d["type"] = 'SUN'
        d["n"] = tuple(z_axis.normalized())  # direction towards the sun
        if half > 1e-4:
            d["cos_spread"] = math.cos(half)
            d["L"] = tuple(strength / (math.pi * math.sin(half) ** 2))  # irradiance = strength
        else:
            d["cos_spread"] = 1.0
            d["L"] = tuple(strength)
    elif t == 'AREA':
        shape = light.shape
        su = light.size
        sv = light.size_y if shape in ('RECTANGLE', 'ELLIPSE') else light.size
        len_u, len_v = x_axis.length * su, y_axis.length * sv
        area = len_u * len_v * (math.pi / 4 if shape in ('DISK', 'ELLIPSE') else 1.0)
        if not (area > 1e-12) or not math.isfinite(area):
            report.warn(("zero-area", obj.name), f"VXPG: area light '{obj.name}' has zero size and emits nothing")
            return False
        if getattr(light, "spread", math.pi) < math.pi - 1e-3:
            report.warn(("spread", obj.name), f"VXPG: area light '{obj.name}': spread is not supported yet "
                        "(rendered as 180°)")
        d["type"] = 'RECT' if shape in ('SQUARE', 'RECTANGLE') else 'ELLIPSE'
        d["axis_u"] = tuple(x_axis.normalized() * (len_u / 2))
        d["axis_v"] = tuple(y_axis.normalized() * (len_v / 2))
        d["L"] = tuple(strength / (math.pi * area))
    else:
        report.warn(("light", t), f"VXPG: light type {t} is not supported")
        return False
    if _has_custom_nodes(light):
        report.warn(("light-nodes", obj.name), f"VXPG: light '{obj.name}': light node trees are ignored")
    scn.add_light(d)
    return True
