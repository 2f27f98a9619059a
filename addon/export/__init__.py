"""Depsgraph -> native scene. One module per kind of data (mesh, materials, lights, world,
camera); this module walks depsgraph.object_instances once and dispatches."""
import time

import numpy as np

from ..native import core
from . import camera, lights, materials, mesh, world


class ExportReport:
    """Warnings collected once per data-block; shown in Blender's report and the CLI JSON."""

    def __init__(self):
        self.warnings = []
        self._seen = set()

    def warn(self, key, message):
        if key not in self._seen:
            self._seen.add(key)
            self.warnings.append(message)


class ExportResult:
    def __init__(self, scene, report, stats):
        self.scene = scene
        self.report = report
        self.stats = stats


def walk_instances(depsgraph, report, mesh_id_for, mats, on_light=None, geometry=True):
    """One pass over depsgraph.object_instances. Geometry goes to {(mesh id, material ids):
    ([matrices], [pass indices])} through mesh_id_for(obj, material ids) (which exports or reuses
    a mesh, -1 = nothing to render); lights go to on_light(obj, matrix_world)."""
    inst_groups = {}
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
        slots = tuple(mats.index(s.material) for s in obj.material_slots) or (0,)
        mid = mesh_id_for(obj, slots)
        if mid < 0:
            continue
        group = inst_groups.setdefault((mid, slots), ([], []))
        group[0].append(np.array(inst.matrix_world, dtype=np.float32))
        group[1].append(obj.original.pass_index if obj.original else obj.pass_index)
    return inst_groups


def add_instance_groups(scn, inst_groups):
    for (mid, slots), (xfs, idx) in inst_groups.items():
        scn.add_instances(mid, np.ascontiguousarray(np.stack(xfs), dtype=np.float32), list(slots),
                          np.asarray(idx, dtype=np.int32))
    return sum(len(v[0]) for v in inst_groups.values())


def scene_warnings(scn, report, mats=None):
    if scn.bad_triangles:
        report.warn("bad", f"VXPG: skipped {scn.bad_triangles} triangles with non-finite or invalid vertices")
    if scn.num_lights == 0 and not (mats is not None and mats.any_emission):
        report.warn("nolight", "VXPG: the scene has no lights, no emissive materials and a black world; "
                    "the image is black")


def export_depsgraph(depsgraph, width, height):
    t0 = time.perf_counter()
    report = ExportReport()
    scn = core().Scene()
    mats = materials.MaterialTable(scn, report)
    meshes = {}  # evaluated data pointer -> native mesh id (one prototype per mesh)
    n_lights = 0

    def mesh_id_for(obj, slots):
        needs = mats.needs(slots)
        key = (mesh.mesh_key(obj), frozenset(needs[0]), frozenset(needs[1]))
        mid = meshes.get(key)
        if mid is None:
            mid = meshes[key] = mesh.export_mesh(scn, obj, report, texture_inputs=(needs, mats))
        return mid

    def on_light(obj, matrix):
        nonlocal n_lights
        n_lights += lights.export_light(scn, obj, matrix, report)

    inst_groups = walk_instances(depsgraph, report, mesh_id_for, mats, on_light)
    n_inst = add_instance_groups(scn, inst_groups)
    world.export_world(scn, depsgraph.scene, report)
    cam = camera.export_camera(scn, depsgraph, width, height, report)
    t_export = time.perf_counter() - t0
    scn.commit()
    scene_warnings(scn, report, mats)
    stats = {"export_seconds": t_export, "bvh_seconds": scn.build_seconds, "triangles": scn.num_triangles,
             "instances": n_inst, "meshes": len(meshes), "lights": scn.num_lights, "camera": cam,
             "images": scn.num_images, "image_bytes": mats.images.bytes}
    return ExportResult(scn, report, stats)
