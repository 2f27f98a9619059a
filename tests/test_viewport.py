"""Viewport session (Rendered shading), driven headless through depsgraph_update_post exactly as
RenderEngine.view_update would be: incremental sync counts, image parity with a final render,
guide reuse/reset, sample limit, pause, navigation preview, and stress (100 edits while rendering)."""
import gc
import os
import time

import bpy
import numpy as np
import pytest

from addon.viewport import ViewportSession
from helpers import open_sample, render_combined

from test_errors import rss_bytes


@pytest.fixture
def handler_session():
    """(make(scene, width, height) -> session) with the session hooked to depsgraph_update_post."""
    made = []

    def make(scene, width=64, height=64, threads=0):
        dg = bpy.context.evaluated_depsgraph_get()
        s = ViewportSession(threads)
        s.update(dg)
        if scene.camera is not None:
            s.set_view_from_scene_camera(dg, width, height)
        else:
            s.set_view(free_view(width, height))
        s.calls = []

        def handler(scn, depsgraph):
            s.calls.append(s.update(depsgraph, depsgraph.updates))

        bpy.app.handlers.depsgraph_update_post.append(handler)
        made.append((s, handler))
        return s

    yield make
    for s, h in made:
        if h in bpy.app.handlers.depsgraph_update_post:
            bpy.app.handlers.depsgraph_update_post.remove(h)
        s.free()


def free_view(width, height, fov=1.2, near=0.1, far=100.0):
    """A navigated (non-camera) perspective view at the origin looking down -Z, as a region gives."""
    t = 1 / np.tan(fov / 2)
    proj = np.array([[t * height / width, 0, 0, 0], [0, t, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)], [0, 0, -1, 0]])
    return {"cam_to_world": np.eye(4).tolist(), "inv_proj": np.linalg.inv(proj).tolist(), "ortho": False,
            "clip_start": near, "clip_end": far, "width": width, "height": height}


def edit():
    bpy.context.view_layer.update()  # runs the depsgraph -> depsgraph_update_post


def counts(s):
    return dict(s.sync.counts)


def delta(before, after, key):
    return after.get(key, 0) - before.get(key, 0)


def first_mesh(scene):
    return next(o for o in scene.objects if o.type == 'MESH' and o.material_slots)


# --- incremental sync -----------------------------------------------------------------------------

def test_transform_edit_exports_no_mesh(handler_session):
    scene = open_sample("door_ajar")
    s = handler_session(scene)
    s.wait(samples=1)
    c0, v0 = counts(s), s.sync.scn.geometry_version
    first_mesh(scene).location.x += 0.05
    edit()
    c1 = counts(s)
    assert len(s.calls) == 1 and s.calls[0].geometry
    assert delta(c0, c1, "meshes") == 0, "a transform edit re-exported a mesh"
    assert delta(c0, c1, "materials") == 0
    assert delta(c0, c1, "instance_rebuilds") == 1
    assert s.sync.scn.geometry_version > v0  # the guide's geometry boxes must be rebuilt


def test_vertex_edit_exports_exactly_one_mesh(handler_session):
    scene = open_sample("door_ajar")
    s = handler_session(scene)
    obj = first_mesh(scene)
    c0, tris0 = counts(s), s.sync.scn.num_triangles
    obj.data.vertices[0].co.z += 0.05
    obj.data.update()
    edit()
    assert delta(c0, counts(s), "meshes") == 1
    assert s.sync.scn.num_triangles == tris0
    # A topology change through a modifier re-exports that object only, with its new triangles.
    mod = obj.modifiers.new("sub", 'SUBSURF')
    mod.levels = 1
    edit()
    assert delta(c0, counts(s), "meshes") == 2
    assert s.sync.scn.num_triangles > tris0


def test_material_edit_exports_no_mesh_and_changes_the_image(handler_session):
    scene = open_sample("cornell_box")
    s = handler_session(scene, 48, 48)
    before = s.wait(samples=4).pixels.copy()
    obj = first_mesh(scene)
    mat = obj.material_slots[0].material
    node = next(n for n in mat.node_tree.nodes if n.bl_idname in ('ShaderNodeBsdfPrincipled', 'ShaderNodeBsdfDiffuse'))
    c0, v0 = counts(s), s.sync.scn.geometry_version
    node.inputs[0].default_value = (0.0, 0.0, 0.9, 1.0)  # a blue floor/wall
    edit()
    c1 = counts(s)
    assert delta(c0, c1, "meshes") == 0, "a material edit re-exported a mesh"
    assert delta(c0, c1, "materials") == 1
    assert delta(c0, c1, "instance_rebuilds") == 0
    assert s.sync.scn.geometry_version == v0  # geometry boxes stay valid
    after = s.wait(samples=4).pixels
    # Blue went up relative to red somewhere in the image.
    ratio_before = before[..., 2].sum() / before[..., 0].sum()
    ratio_after = after[..., 2].sum() / after[..., 0].sum()
    assert ratio_after > ratio_before * 1.1


def test_an_update_failing_half_way_loses_no_object(handler_session, monkeypatch):
    """Found broken: when an update failed after the instances were cleared (their signature
    already stored), the next edit that moved nothing kept the empty scene: objects silently
    missing. Now a failed update drops the sync state and the next one exports everything."""
    from addon.export import sync
    scene = open_sample("cornell_box")
    s = handler_session(scene, 32, 32)
    n_inst = s.sync.scn.num_instances
    assert n_inst > 1
    real = sync.add_instance_groups

    def fails_half_way(scn, groups):
        real(scn, dict(list(groups.items())[:1]))
        raise RuntimeError("injected failure")

    monkeypatch.setattr(sync, "add_instance_groups", fails_half_way)
    first_mesh(scene).location.x += 0.01
    edit()  # the handler's exception is Blender's to print; the update did not finish
    assert len(s.calls) == 0
    monkeypatch.undo()
    mat = first_mesh(scene).material_slots[0].material
    next(n for n in mat.node_tree.nodes if n.bl_idname.startswith('ShaderNodeBsdf')).inputs[0].default_value[0] = 0.3
    edit()  # a material edit: no instance changed
    assert len(s.calls) == 1 and s.sync.scn.num_instances == n_inst
    f = s.wait(samples=1)
    assert f is not None and f.pixels.mean() > 1e-3


def test_light_and_world_edits_export_no_mesh(handler_session):
    scene = open_sample("cornell_box")
    s = handler_session(scene, 32, 32)
    m0 = s.wait(samples=2).pixels[..., :3].mean()
    c0 = counts(s)
    lamp = next(o for o in scene.objects if o.type == 'LIGHT')
    lamp.data.energy *= 2
    edit()
    c1 = counts(s)
    assert delta(c0, c1, "meshes") == 0 and delta(c0, c1, "lights") >= 1
    m1 = s.wait(samples=2).pixels[..., :3].mean()
    assert m1 > 1.5 * m0


def test_adding_and_deleting_objects_and_instances(handler_session):
    scene = open_sample("cornell_box")
    s = handler_session(scene, 32, 32)
    n0, meshes0 = s.sync.scn.num_instances, s.sync.scn.num_meshes
    obj = first_mesh(scene)
    dup = obj.copy()  # a linked duplicate: shares the mesh prototype
    dup.location.z += 0.3
    scene.collection.objects.link(dup)
    edit()
    assert s.sync.scn.num_instances == n0 + 1
    # Blender tags the shared Mesh as geometry-updated when its user count changes, so it is
    # exported again (at most once); it must stay one prototype for both objects.
    assert s.sync.scn.num_meshes == meshes0
    c0 = counts(s)
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(0, 0, 0.5))
    edit()
    assert s.sync.scn.num_instances == n0 + 2
    assert s.sync.scn.num_meshes == meshes0 + 1
    assert delta(c0, counts(s), "meshes") == 1
    cube = bpy.context.active_object
    tris = s.sync.scn.num_triangles
    bpy.data.objects.remove(cube)
    edit()
    assert s.sync.scn.num_instances == n0 + 1
    assert s.sync.scn.num_triangles == tris - 12
    bpy.data.objects.remove(dup)
    edit()
    assert s.sync.scn.num_instances == n0
    f = s.wait(samples=1)
    assert f is not None and np.isfinite(f.pixels).all()


def test_hiding_an_object_removes_it(handler_session):
    scene = open_sample("cornell_box")
    s = handler_session(scene, 32, 32)
    n0 = s.sync.scn.num_instances
    obj = first_mesh(scene)
    obj.hide_render = True  # the viewport shows what renders
    obj.hide_viewport = True
    edit()
    assert s.sync.scn.num_instances == n0 - 1


# --- image parity, guide state, limits --------------------------------------------------------------

def test_viewport_image_matches_final_render_within_noise(handler_session):
    scene = open_sample("cornell_box")
    size, spp = 48, 16
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.vxpg.samples = spp
    scene.vxpg.viewport_samples = spp
    s = handler_session(scene, size, size)
    f = s.wait(samples=spp)
    assert f.samples == spp and not f.preview and (f.width, f.height) == (size, size)
    vp = f.pixels[..., :3]
    final = render_combined(scene, samples=spp, seed=0)
    other_seed = render_combined(scene, samples=spp, seed=1)
    assert abs(vp.mean() / final.mean() - 1) < 0.01
    # Same seed: the viewport differs from the final render no more than two seeds differ from
    # each other (they share the random streams; only float round-off separates the BVH layouts).
    d_same = np.sqrt(np.mean((vp - final) ** 2))
    d_noise = np.sqrt(np.mean((other_seed - final) ** 2))
    assert d_same < 0.5 * d_noise, (d_same, d_noise)
    if os.environ.get("VXPG_VERBOSE"):
        print(f"viewport vs final (same seed) RMS {d_same:.5f}, two seeds RMS {d_noise:.5f}")


def test_camera_change_reuses_guide_geometry_and_transform_rebuilds_it(handler_session):
    scene = open_sample("door_ajar")
    scene.vxpg.use_guiding = True
    s = handler_session(scene, 48, 32)
    s.wait(samples=2)
    st0 = s.status()
    assert st0["guide_cache_builds"] == 1 and st0["guide_cache_hits"] == 0
    cam = dict(s.view)
    m = [list(r) for r in cam["cam_to_world"]]
    m[0][3] += 0.02
    cam["cam_to_world"] = m
    s.set_view(cam)
    s.wait(samples=2)
    st1 = s.status()
    assert st1["guide_cache_builds"] == 1 and st1["guide_cache_hits"] == 1, st1
    first_mesh(scene).location.y += 0.01
    edit()
    s.wait(samples=2)
    st2 = s.status()
    assert st2["guide_cache_builds"] == 2, st2


def test_sample_limit_then_idle_and_pause(handler_session):
    scene = open_sample("cornell_box")
    scene.vxpg.viewport_samples = 3
    s = handler_session(scene, 32, 32)
    f = s.wait(samples=3)
    assert f.samples == 3
    end = time.perf_counter() + 10
    while s.status()["running"] and time.perf_counter() < end:
        time.sleep(0.01)
    st = s.status()
    assert st["idle"] and not st["running"] and st["samples"] == 3, st
    assert not s.is_rendering()
    scene.vxpg.viewport_samples = 0  # unlimited; then pause
    scene.vxpg.viewport_pause = True
    edit()
    time.sleep(0.3)
    v = s.status()["version"]
    time.sleep(0.3)
    assert s.status()["version"] == v, "a paused viewport kept rendering"
    scene.vxpg.viewport_pause = False
    edit()
    assert s.wait(samples=2) is not None and s.status()["samples"] >= 2


def test_first_frame_after_a_change_is_a_reduced_resolution_preview(handler_session):
    scene = open_sample("door_ajar")
    scene.vxpg.viewport_pixel_size = '4'
    s = handler_session(scene, 64, 48)
    f = s.wait()
    assert f.preview and (f.width, f.height) == (16, 12) and f.samples == 0
    f = s.wait(samples=1)
    assert not f.preview and (f.width, f.height) == (64, 48)
    scene.vxpg.viewport_pixel_size = '1'
    edit()
    f = s.wait()
    assert not f.preview and (f.width, f.height) == (64, 48)


def test_bad_scenes_do_not_break_the_viewport(handler_session, empty_scene):
    s = handler_session(empty_scene, 16, 16)  # no objects, no camera needed for a region view
    f = s.wait(samples=1)
    assert f is not None and np.all(f.pixels[..., :3] == 0)
    me = bpy.data.meshes.new("bad")
    me.from_pydata([(0, 0, 0), (1, 0, 0), (float("nan"), 1, 0)], [], [(0, 1, 2)])
    ob = bpy.data.objects.new("bad", me)
    empty_scene.collection.objects.link(ob)
    edit()
    f = s.wait(samples=1)
    assert np.isfinite(f.pixels).all()
    assert s.sync.scn.bad_triangles == 1
    assert not s.errors


# --- stress -----------------------------------------------------------------------------------------

def test_hundred_edits_while_rendering_no_deadlock_memory_stable(handler_session):
    scene = open_sample("door_ajar")
    scene.vxpg.use_guiding = True
    s = handler_session(scene, 96, 64)
    s.wait(samples=2)
    obj = first_mesh(scene)
    mat = obj.material_slots[0].material
    node = next(n for n in mat.node_tree.nodes if n.bl_idname in ('ShaderNodeBsdfPrincipled', 'ShaderNodeBsdfDiffuse'))
    cam = dict(s.view)

    def burst(n):
        for i in range(n):
            k = i % 4
            if k == 0:
                obj.location.x += 0.001 * (1 if i % 8 else -3)
            elif k == 1:
                obj.data.vertices[0].co.z += 0.0005
                obj.data.update()
            elif k == 2:
                node.inputs[0].default_value = (0.5 + 0.001 * (i % 50), 0.5, 0.5, 1)
            edit()
            if k == 3:
                m = [list(r) for r in cam["cam_to_world"]]
                m[0][3] += 0.001 * (i % 7)
                s.set_view(dict(cam, cam_to_world=m))
            s.frame()  # what view_draw does between edits
            time.sleep(0.003 * (i % 5))  # let stops land in every phase: preview, guide set-up, passes

    burst(20)  # warm-up: allocator pools, caches
    gc.collect()
    before = rss_bytes()
    t0 = time.perf_counter()
    burst(100)
    elapsed = time.perf_counter() - t0
    f = s.wait(samples=2, timeout=30)
    gc.collect()
    growth = rss_bytes() - before
    assert f is not None and f.samples >= 2 and np.isfinite(f.pixels).all()
    assert not s.errors
    assert elapsed < 60, f"100 edits took {elapsed:.1f} s"
    assert growth < 40 * 2 ** 20, f"RSS grew by {growth / 2**20:.1f} MB over 100 edits"
    if os.environ.get("VXPG_VERBOSE"):
        print(f"100 edits: {elapsed:.2f} s, RSS growth {growth / 2**20:.1f} MB")


def test_texture_and_image_edits_in_the_viewport(handler_session):
    """A material gaining an image texture re-exports the meshes that now need UVs (only those),
    and painting into the image updates the viewport."""
    import numpy as np
    scene = open_sample("cornell_box")
    s = handler_session(scene, 32, 32)
    s.wait(samples=1)
    obj = first_mesh(scene)
    mat = obj.material_slots[0].material
    nt = mat.node_tree
    node = next(n for n in nt.nodes if n.bl_idname in ('ShaderNodeBsdfPrincipled', 'ShaderNodeBsdfDiffuse'))
    img = bpy.data.images.new("paint", 4, 4)
    img.pixels.foreach_set(np.tile([1.0, 0.0, 0.0, 1.0], 16).astype(np.float32))
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    nt.links.new(tex.outputs["Color"], node.inputs[0])
    c0 = counts(s)
    edit()
    users = sum(1 for o in scene.objects if o.type == 'MESH' and any(sl.material == mat for sl in o.material_slots))
    assert 1 <= delta(c0, counts(s), "meshes") <= users  # UVs for this material's meshes only
    red = s.wait(samples=2).pixels[..., :3].reshape(-1, 3).sum(0)
    img.pixels.foreach_set(np.tile([0.0, 0.0, 1.0, 1.0], 16).astype(np.float32))
    img.update_tag()  # what texture painting does; it reaches the depsgraph as an Image update
    edit()
    blue = s.wait(samples=2).pixels[..., :3].reshape(-1, 3).sum(0)
    assert blue[2] / blue[0] > 1.2 * red[2] / red[0], (red, blue)


def test_adaptive_sampling_lets_the_viewport_go_idle(handler_session):
    """With a noise threshold and no sample limit, the viewport stops once every pixel converged."""
    scene = open_sample("cornell_box")
    p = scene.vxpg
    p.viewport_samples = 0
    p.use_adaptive_sampling, p.adaptive_threshold = True, 0.3
    p.use_guiding = False
    s = handler_session(scene, 32, 32)
    end = time.perf_counter() + 30
    while s.status()["running"] and time.perf_counter() < end:
        time.sleep(0.01)
    st = s.status()
    assert st["idle"] and not st["running"] and 0 < st["samples"] < 4096, st


def _smoothness(px):
    return float(np.mean(np.abs(np.diff(np.asarray(px)[..., :3], axis=1))))


def test_viewport_denoising_shows_denoised_frames_of_the_current_job(handler_session):
    scene = open_sample("cornell_box")
    p = scene.vxpg
    p.viewport_samples, p.use_guiding = 64, False
    p.use_viewport_denoising, p.viewport_denoising_start_sample = True, 2
    s = handler_session(scene, 96, 96)
    f = s.wait_denoised(samples=2)
    assert f is not None and f.denoised and f.samples >= 2, s.stats_text()
    raw = s._frame
    assert np.isfinite(f.pixels).all()
    assert _smoothness(f.pixels) < 0.5 * _smoothness(raw.pixels)
    assert "Denoised at" in s.stats_text()
    # view_draw's call never waits for the denoiser.
    t = time.perf_counter()
    for _ in range(20):
        s.frame()
    assert (time.perf_counter() - t) / 20 < 0.02
    # An edit starts a new job: nothing of the old job is shown or denoised after it.
    old_job = s._job
    first_mesh(scene).location.x += 0.01
    edit()
    assert s._job != old_job
    f2 = s.frame()
    assert not (f2.denoised and f2.job == old_job)
    f2 = s.wait_denoised(samples=2)
    assert f2.denoised and f2.job == s._job
    versions = list(s._denoiser.denoised_versions)
    assert versions == sorted(set(versions)), f"a frame was denoised twice: {versions}"
    f3 = s.wait_denoised(samples=64, timeout=60)  # the final image (sample limit) is denoised too
    assert f3.denoised and f3.samples == 64 and not s.status()["running"]


def test_viewport_denoising_without_the_library_keeps_raw_frames(handler_session, monkeypatch):
    from addon import denoise
    monkeypatch.setattr(denoise, "_loaded", None)
    monkeypatch.setenv(denoise.ENV_LIBRARY, "/nonexistent/libOpenImageDenoise.so.2")
    scene = open_sample("cornell_box")
    scene.vxpg.viewport_samples = 8
    scene.vxpg.use_viewport_denoising = True
    s = handler_session(scene, 32, 32)
    f = s.wait_denoised(samples=1, timeout=20)
    assert f is not None and not f.denoised
    assert "library not found" in s.stats_text()


def test_viewport_render_region_renders_only_the_region(handler_session):
    from types import SimpleNamespace
    from addon.export.camera import region_window
    scene = open_sample("cornell_box")
    scene.vxpg.use_guiding = False
    scene.vxpg.viewport_samples = 2
    s = handler_session(scene, 64, 48)
    full = s.wait(samples=2)
    view = dict(s.view)
    # The 3D view's own render border (not looking through the camera).
    region = SimpleNamespace(width=64, height=48)
    rv3d = SimpleNamespace(view_perspective='PERSP')
    space = SimpleNamespace(camera=None, use_render_border=True, render_border_min_x=0.25,
                            render_border_max_x=0.75, render_border_min_y=0.5, render_border_max_y=1.0)
    window = region_window(region, rv3d, space, scene)
    assert window == [16, 24, 32, 24]
    s.set_view(dict(view, window=window))
    part = s.wait(samples=2)
    assert (part.width, part.height) == (32, 24) and s.window(part) == window
    np.testing.assert_allclose(part.pixels, full.pixels[24:48, 16:48], rtol=1e-3, atol=1e-5)
    space.use_render_border = False
    assert region_window(region, rv3d, space, scene) is None
    space.use_render_border, space.render_border_min_x, space.render_border_max_x = True, 0.5, 0.5
    s.set_view(dict(view, window=region_window(region, rv3d, space, scene)))  # empty: nothing drawn
    assert s.frame() is None and not s.status()["running"]


def test_camera_view_region_window_is_the_scene_render_region():
    """Looking through the camera, the scene's Render Region maps into the camera frame."""
    from types import SimpleNamespace
    from addon.export.camera import region_window
    scene = open_sample("cornell_box")
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 80, 60, 100
    cam = scene.camera
    dg = bpy.context.evaluated_depsgraph_get()
    # A region showing exactly the camera frame (zoomed so that the frame fills it).
    persp = cam.calc_matrix_camera(dg, x=80, y=60) @ cam.matrix_world.normalized().inverted()
    region = SimpleNamespace(width=80, height=60)
    rv3d = SimpleNamespace(view_perspective='CAMERA', perspective_matrix=persp)
    space = SimpleNamespace(camera=cam, use_render_border=False)
    r.use_border = False
    assert region_window(region, rv3d, space, scene) is None
    r.use_border = True
    r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.25, 0.5, 0.5, 1.0
    x, y, w, h = region_window(region, rv3d, space, scene)
    assert abs(x - 20) <= 1 and abs(y - 30) <= 1 and abs(w - 20) <= 1 and abs(h - 30) <= 1, (x, y, w, h)
