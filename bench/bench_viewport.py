"""Viewport latency: time from an edit to the first updated frame of the ViewportSession (the
object RenderEngine.view_update/view_draw drive), on door_ajar at 640x360 and on a 1M-triangle
scene, guiding on. Edits go through bpy + view_layer.update() -> depsgraph_update_post -> sync,
as in Blender; the clock starts before the edit, so Blender's own depsgraph evaluation is included
(reported separately). Also: first full-resolution frame and samples/s while idle.
Results: bench/results/viewport.md.

    build/venv313/bin/python bench/bench_viewport.py [--reps N]
"""
import os
import statistics
import sys
import tempfile
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import ROOT, machine, md_table, write_report  # noqa: E402

sys.path.insert(0, ROOT)
import addon  # noqa: E402
from addon.viewport import ViewportSession  # noqa: E402

from bench_throughput import make_million_triangle_blend  # noqa: E402

W, H = 640, 360


def wait_new_job_frame(s, job, full=False, timeout=30.0):
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        f = s.frame()
        if f is not None and f.job == job and (not full or not f.preview):
            return time.perf_counter(), f
        time.sleep(0.0002)
    raise RuntimeError("no frame")


def measure(blend, label, reps):
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.render.engine = 'VXPG'
    scene.vxpg.use_guiding = True
    scene.vxpg.viewport_samples = 0
    dg = bpy.context.evaluated_depsgraph_get()
    s = ViewportSession()
    t = time.perf_counter()
    s.update(dg)
    s.set_view_from_scene_camera(dg, W, H)
    _, f = wait_new_job_frame(s, s._job, full=True, timeout=120)
    initial = time.perf_counter() - t
    tris = s.sync.scn.num_triangles
    timing = {}

    def handler(scn, depsgraph):
        t0 = time.perf_counter()
        s.update(depsgraph, depsgraph.updates)
        timing["sync"] = time.perf_counter() - t0
        timing["sync_start"] = t0

    bpy.app.handlers.depsgraph_update_post.append(handler)
    obj = max((o for o in scene.objects if o.type == 'MESH'), key=lambda o: len(o.evaluated_get(dg).data.polygons))
    mat = next((sl.material for o in scene.objects if o.type == 'MESH' for sl in o.material_slots if sl.material),
               None)
    if mat is None:
        mat = bpy.data.materials.new("bench")
        mat.use_nodes = True
        obj.data.materials.append(mat)
        bpy.context.view_layer.update()
    node = next(n for n in mat.node_tree.nodes if n.bl_idname in ('ShaderNodeBsdfPrincipled', 'ShaderNodeBsdfDiffuse'))
    cam = dict(s.view)
    rows = {"camera": [], "material": [], "transform": []}
    full = {"camera": [], "material": [], "transform": []}
    parts = {"material": [], "transform": []}
    exports = {"camera": 0, "material": 0, "transform": 0}
    for i in range(reps):
        for kind in ("camera", "material", "transform"):
            time.sleep(0.3)  # let the previous job reach its guided passes (the realistic state)
            n_meshes = s.sync.counts["meshes"]
            t0 = time.perf_counter()
            if kind == "camera":
                m = [list(r) for r in cam["cam_to_world"]]
                m[0][3] += 0.01 * (1 + i % 3)
                s.set_view(dict(cam, cam_to_world=m))
            elif kind == "material":
                node.inputs[0].default_value = (0.5 + 0.01 * (i % 10), 0.5, 0.5, 1.0)
                bpy.context.view_layer.update()
                parts["material"].append((timing["sync_start"] - t0, timing["sync"]))
            else:
                obj.location.x += 0.001 if i % 2 else -0.001
                bpy.context.view_layer.update()
                parts["transform"].append((timing["sync_start"] - t0, timing["sync"]))
            t1, f = wait_new_job_frame(s, s._job)
            rows[kind].append(t1 - t0)
            t2, f = wait_new_job_frame(s, s._job, full=True)
            full[kind].append(t2 - t0)
            exports[kind] += s.sync.counts["meshes"] - n_meshes
    time.sleep(2.0)
    st = s.status()
    bpy.app.handlers.depsgraph_update_post.remove(handler)
    s.free()
    out = []
    for kind in ("camera", "material", "transform"):
        ms = [1000 * x for x in rows[kind]]
        fs = [1000 * x for x in full[kind]]
        extra = ""
        if kind in parts:
            dg_ms = statistics.median(1000 * a for a, _ in parts[kind])
            sy_ms = statistics.median(1000 * b for _, b in parts[kind])
            extra = f"{dg_ms:.1f} / {sy_ms:.1f}"
        out.append([label, f"{tris:,}", kind, f"{statistics.median(ms):.1f}", f"{max(ms):.1f}",
                    f"{statistics.median(fs):.1f}", extra or "–", exports[kind]])
    return out, {"initial_seconds": initial, "idle_spp_per_second": st["samples_per_second"],
                 "guide_cache": (st["guide_cache_hits"], st["guide_cache_builds"])}


def main():
    reps = int(sys.argv[sys.argv.index("--reps") + 1]) if "--reps" in sys.argv else 10
    addon.register()
    tmp = tempfile.mkdtemp(prefix="vxpg_bench_vp_")
    million = os.path.join(tmp, "million.blend")
    make_million_triangle_blend(million)
    info = machine()
    rows, extra = [], []
    for blend, label in ((os.path.join(ROOT, "sample_blends", "door_ajar.blend"), "door_ajar"),
                         (million, "Suzanne subdiv 5")):
        r, e = measure(blend, label, reps)
        rows += r
        extra.append([label, f"{e['initial_seconds']:.2f}", f"{e['idle_spp_per_second']:.2f}",
                      f"{e['idle_spp_per_second'] * W * H / 1e6:.2f}"])
        print(r, e, flush=True)
    md = [f"# Viewport latency ({W}x{H}, guiding on, navigation pixel size 4)\n",
          f"Machine: {info['cpu']}, {info['cores']} cores, load {info['load'][0]:.2f}. "
          f"{reps} edits of each kind per scene; clock starts before the edit (bpy property write + "
          "view_layer.update(), i.e. Blender's depsgraph evaluation is included) and stops when "
          "ViewportSession.frame() returns the new job's first image (reduced resolution preview) "
          "and its first full-resolution image. Last column: Blender's depsgraph evaluation before "
          "our handler runs / our sync (stop thread + export + commit + restart), medians.\n",
          md_table(["scene", "triangles", "edit", "first frame median (ms)", "first frame max (ms)",
                    "first full-res frame median (ms)", "depsgraph / sync (ms)",
                    "meshes re-exported"], rows),
          "\n## Start-up and idle rate\n",
          md_table(["scene", "initial sync to first full-res frame (s)", "idle samples/s (full res)",
                    "Msamples/s"], extra),
          "\nTargets (issue 5): first updated frame < 100 ms after a camera or material change, "
          "< 150 ms after a transform edit, on the 1M-triangle scene.\n",
          f"\nRerun: `build/venv313/bin/python bench/bench_viewport.py --reps {reps}`\n"]
    write_report("viewport", md)
    addon.unregister()
    os._exit(0)


if __name__ == "__main__":
    main()
