"""Depsgraph -> native scene. One module per kind of data (mesh, materials, lights, world,
camera); this module walks depsgraph.object_instances once and dispatches."""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..native import core
from . import camera, lights, materials, mesh, textures, transforms, world

if TYPE_CHECKING:
    from collections.abc import Callable, Hashable

    import bpy
    import vxpg_core
    from mathutils import Matrix

# Identity of a depsgraph instance (instance_key): object name, instancer name, persistent id.
InstanceKey = tuple[str, str, tuple[int, ...]]
# walk_instances' result: (mesh id, material ids) -> (matrices (4, 4), pass indices, motion (steps, 4, 4)).
InstanceGroups = dict[tuple[int, tuple[int, ...]], tuple[list[np.ndarray], list[int], list[np.ndarray]]]


class ExportReport:
    """Warnings collected once per data-block; shown in Blender's report and the CLI JSON."""

    def __init__(self) -> None:
        self.warnings: list[str] = []
        self._seen: set[Hashable] = set()

    def warn(self, key: Hashable, message: str) -> None:
        if key not in self._seen:
            self._seen.add(key)
            self.warnings.append(message)


class ExportResult:
    def __init__(self, scene: vxpg_core.Scene, report: ExportReport, stats: dict[str, Any]) -> None:
        self.scene = scene
        self.report = report
        self.stats = stats


MOTION_STEPS = 3  # transform samples over the shutter (Cycles' default: 3 for object motion)


def instance_key(inst: bpy.types.DepsgraphObjectInstance) -> InstanceKey:
    """Identity of a depsgraph instance across frame_set() calls (motion blur)."""
    parent = inst.parent.original.name if inst.is_instance and inst.parent else ""
    return (inst.object.original.name, parent, tuple(inst.persistent_id) if inst.is_instance else ())


def motion_matrices(engine: bpy.types.RenderEngine | None, depsgraph: bpy.types.Depsgraph,
                    report: ExportReport) -> dict[InstanceKey, np.ndarray] | None:
    """{instance key: (steps, 4, 4)} over the shutter, or None without motion blur. Uses
    RenderEngine.frame_set, like Cycles: shutter in frames around (CENTER), after (START) or
    before (END) the current frame."""
    scene = depsgraph.scene
    r = scene.render
    if engine is None or not r.use_motion_blur or r.motion_blur_shutter <= 0:
        return None
    frame, sub = scene.frame_current, scene.frame_subframe
    start = {'START': 0.0, 'CENTER': -0.5, 'END': -1.0}.get(r.motion_blur_position, -0.5)
    times = [frame + sub + r.motion_blur_shutter * (start + i / (MOTION_STEPS - 1)) for i in range(MOTION_STEPS)]
    out: dict[InstanceKey, list[np.ndarray]] = {}
    try:
        for k, t in enumerate(times):
            f = math.floor(t)
            engine.frame_set(int(f), float(t - f))
            for inst in depsgraph.object_instances:
                if inst.object.type == 'LIGHT':
                    continue
                cyc = getattr(inst.object.original, "cycles", None)
                if cyc is not None and not getattr(cyc, "use_motion_blur", True):
                    continue
                out.setdefault(instance_key(inst), []).append(np.array(inst.matrix_world, dtype=np.float32))
    finally:
        engine.frame_set(frame, sub)
    return {k: np.stack(v) for k, v in out.items() if len(v) == MOTION_STEPS}


def walk_instances(depsgraph: bpy.types.Depsgraph, report: ExportReport,
                   mesh_id_for: Callable[[bpy.types.Object, tuple[int, ...]], int] | None,
                   mats: materials.MaterialTable,
                   on_light: Callable[[bpy.types.Object, Matrix], None] | None = None, geometry: bool = True,
                   motion: dict[InstanceKey, np.ndarray] | None = None) -> InstanceGroups:
    """One pass over depsgraph.object_instances. Geometry goes to {(mesh id, material ids):
    ([matrices], [pass indices])} through mesh_id_for(obj, material ids) (which exports or reuses
    a mesh, -1 = nothing to render); lights go to on_light(obj, matrix_world)."""
    inst_groups: InstanceGroups = {}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if not inst.is_instance and not getattr(inst, "show_self", True):
            continue
        if obj.type == 'LIGHT':
            if on_light is not None:
                on_light(obj, inst.matrix_world)
            continue
        if not geometry:
            continue
        if obj.type not in mesh.GEOMETRY_TYPES:
            if obj.type in mesh.UNSUPPORTED_TYPES:
                report.warn(("type", obj.type), f"VXPG: {obj.type.lower()} objects are not supported yet "
                            f"(skipped '{obj.name}')")
            continue
        m = np.array(inst.matrix_world, dtype=np.float32)
        if not transforms.usable(m):  # a broken file or driver: skip this object, render the rest
            report.warn(("xf", obj.name), f"VXPG: object '{obj.name}' has a non-finite transform (skipped)")
            continue
        slots = tuple(mats.index(s.material) for s in obj.material_slots) or (0,)
        mid = mesh_id_for(obj, slots)
        if mid < 0:
            continue
        group = inst_groups.setdefault((mid, slots), ([], [], []))
        group[0].append(m)
        group[1].append(obj.original.pass_index if obj.original else obj.pass_index)
        if motion is not None:
            steps = motion.get(instance_key(inst))
            if steps is None or not transforms.usable(steps):
                steps = np.broadcast_to(m, (MOTION_STEPS, 4, 4))  # no (usable) motion: static
            group[2].append(steps)
    return inst_groups


def add_instance_groups(scn: vxpg_core.Scene, inst_groups: InstanceGroups) -> int:
    for (mid, slots), (xfs, idx, motion) in inst_groups.items():
        mo = np.ascontiguousarray(np.stack(motion), dtype=np.float32) if motion else None
        scn.add_instances(mid, np.ascontiguousarray(np.stack(xfs), dtype=np.float32), list(slots),
                          np.asarray(idx, dtype=np.int32), mo)
    return sum(len(v[0]) for v in inst_groups.values())


def scene_warnings(scn: vxpg_core.Scene, report: ExportReport, mats: materials.MaterialTable | None = None) -> None:
    if scn.bad_triangles:
        report.warn("bad", f"VXPG: skipped {scn.bad_triangles} triangles with non-finite or invalid vertices")
    if scn.num_lights == 0 and not (mats is not None and mats.any_emission):
        report.warn("nolight", "VXPG: the scene has no lights, no emissive materials and a black world; "
                    "the image is black")


def export_depsgraph(depsgraph: bpy.types.Depsgraph, width: int, height: int,
                     engine: bpy.types.RenderEngine | None = None,
                     cancel: vxpg_core.CancelFlag | None = None) -> ExportResult:
    """The native scene of a final render. cancel: a CancelFlag that stops the world bake and
    the BVH build (they raise Cancelled)."""
    t0 = time.perf_counter()
    report = ExportReport()
    motion = motion_matrices(engine, depsgraph, report)
    scn = core().Scene()
    scn.use_light_tree = bool(depsgraph.scene.vxpg.use_light_tree)
    mats = materials.MaterialTable(scn, report, textures.texture_limit(depsgraph.scene))
    # (evaluated data pointer, UV and tangent layers read) -> native mesh id (one prototype per mesh)
    meshes: dict[tuple[tuple[str, int], frozenset[str], frozenset[str]], int] = {}
    n_lights = 0

    def mesh_id_for(obj: bpy.types.Object, slots: tuple[int, ...]) -> int:
        needs = mats.needs(slots)
        key = (mesh.mesh_key(obj), frozenset(needs[0]), frozenset(needs[1]))
        mid = meshes.get(key)
        if mid is None:
            mid = meshes[key] = mesh.export_mesh(scn, obj, report, texture_inputs=(needs, mats))
        return mid

    def on_light(obj: bpy.types.Object, matrix: Matrix) -> None:
        nonlocal n_lights
        n_lights += lights.export_light(scn, obj, matrix, report)

    inst_groups = walk_instances(depsgraph, report, mesh_id_for, mats, on_light, motion=motion)
    mats.images.finish()  # decode the scene's image files in parallel
    n_inst = add_instance_groups(scn, inst_groups)
    world.export_world(scn, depsgraph.scene, report, bake=True, cancel=cancel)
    cam = camera.export_camera(scn, depsgraph, width, height, report)
    t_export = time.perf_counter() - t0
    scn.commit(cancel=cancel)
    scene_warnings(scn, report, mats)
    stats = {"export_seconds": t_export, "bvh_seconds": scn.build_seconds,
             "scene_seconds": time.perf_counter() - t0, "triangles": scn.num_triangles,
             "instances": n_inst, "meshes": len(meshes), "lights": scn.num_lights, "camera": cam,
             "images": scn.num_images, "image_bytes": mats.images.bytes,
             "images_decoded_natively": mats.images.native_decoded}
    return ExportResult(scn, report, stats)
