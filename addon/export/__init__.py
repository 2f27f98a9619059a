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


def export_depsgraph(depsgraph, width, height):
    t0 = time.perf_counter()
    report = ExportReport()
    scn = core().Scene()
    mats = materials.MaterialTable(scn, report)
    meshes = {}          # evaluated data pointer -> native mesh id (one prototype per mesh)
    inst_groups = {}     # (mesh id, material tuple) -> [matrices], [object indices]
    n_lights = 0
    for inst in depsgraph.object_instances:
        obj = inst.object
        if not inst.is_instance and not getattr(inst, "show_self", True):
            continue
        if obj.type == 'LIGHT':
            if lights.export_light(scn, obj, inst.matrix_world, report):
                n_lights += 1
            continue
        if obj.type not in mesh.GEOMETRY_TYPES:
            if obj.type in mesh.UNSUPPORTED_TYPES:
                report.warn(("type", obj.type), f"VXPG: {obj.type.lower()} objects are not supported yet "
                            f"(skipped '{obj.name}')")
            continue
        key = mesh.mesh_key(obj)
        mid = meshes.get(key)
        if mid is None:
            mid = mesh.export_mesh(scn, obj, report)
            meshes[key] = mid
        if mid < 0:
            continue
        slots = tuple(mats.index(s.material) for s in obj.material_slots) or (0,)
        group = inst_groups.setdefault((mid, slots), ([], []))
        group[0].append(np.array(inst.matrix_world, dtype=np.float32))
        group[1].append(obj.original.pass_index if obj.original else obj.pass_index)
    for (mid, slots), (xfs, idx) in inst_groups.items():
        scn.add_instances(mid, np.ascontiguousarray(np.stack(xfs), dtype=np.float32), list(slots),
                          np.asarray(idx, dtype=np.int32))
    world.export_world(scn, depsgraph.scene, report)
    cam = camera.export_camera(scn, depsgraph, width, height, report)
    t_export = time.perf_counter() - t0
    scn.commit()
    if scn.bad_triangles:
        report.warn("bad", f"VXPG: skipped {scn.bad_triangles} triangles with non-finite or invalid vertices")
    if scn.num_lights == 0:
        report.warn("nolight", "VXPG: the scene has no lights, no emissive materials and a black world; "
                    "the image is black")
    stats = {"export_seconds": t_export, "bvh_seconds": scn.build_seconds, "triangles": scn.num_triangles,
             "instances": sum(len(v[0]) for v in inst_groups.values()), "meshes": len(meshes),
             "lights": scn.num_lights, "camera": cam}
    return ExportResult(scn, report, stats)
