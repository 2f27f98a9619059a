"""Cancellation and bad input: the engine must stop cleanly, keep what it rendered, warn about
what it skipped and refuse impossible renders with a clear error instead of crashing."""
import re
import resource
import threading
import time

import bpy
import numpy as np
import pytest

from addon import final_render
from helpers import layer_pass, msb, render_to_exr

BIG_SAMPLES = 1 << 24  # the property's maximum: never finishes in the test's lifetime



def rss_bytes():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmRSS")


def peak_rss_bytes():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def small(scene, size=32, samples=2):
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.vxpg.samples = samples
    scene.vxpg.max_bounces = 3
    return scene


def lit_box_scene(scene, size=32, samples=2):
    small(scene, size, samples)
    white = msb.material("White")
    msb.box("Box", (-1, -1, 0), (1, 1, 2), white)
    msb.quad("Floor", (-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0), white)
    msb.camera((0, -6, 2.5), (0, 0, 1))
    msb.light("Lamp", 'AREA', (0, -1, 4), energy=300.0, size=1.0)
    return scene


def set_world_color(scene, color, strength=1.0):
    w = bpy.data.worlds.new("TestWorld")
    scene.world = w
    w.color = color
    w.use_nodes = True
    bg = w.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = strength
    return w


def render_cancelled(scene, after=0.5, path=None):
    """Render with an effectively endless sample count and press 'Esc' (request_cancel) after
    `after` seconds. request_cancel is re-sent until the render returns, in case the first one
    fired before run() cleared the flag; a time limit is the backstop if cancelling is broken."""
    scene.vxpg.samples = BIG_SAMPLES
    scene.vxpg.time_limit = 10.0
    done = threading.Event()

    def canceller():
        if done.wait(after):
            return
        while not done.is_set():
            final_render.request_cancel()
            done.wait(0.1)

    t = threading.Thread(target=canceller, daemon=True)
    del final_render.LAST_STATS[:]
    t0 = time.perf_counter()
    t.start()
    try:
        ch = render_to_exr(scene, path)
    finally:
        done.set()
        t.join()
    return ch, time.perf_counter() - t0


# --- cancellation -------------------------------------------------------------------------------

def test_cancel_mid_render_keeps_partial_result(empty_scene, tmp_path):
    scene = lit_box_scene(empty_scene, size=48)
    scene.view_layers[0].vxpg.use_pass_sample_count = True
    out = tmp_path / "cancelled.exr"
    ch, wall = render_cancelled(scene, after=0.6, path=str(out))
    assert wall < 8, f"cancel took {wall:.1f} s to stop the render (time limit backstop is 10 s)"
    assert out.is_file(), "the cancelled render's result was not written"
    assert "Render Result" in bpy.data.images
    stats = final_render.LAST_STATS[-1]
    assert stats["cancelled"] is True, stats
    assert 0 < stats["spp"] < BIG_SAMPLES, stats
    count = ch["ViewLayer.Sample Count.X"]
    assert 0 < count.max() < BIG_SAMPLES and count.min() > 0, (count.min(), count.max())
    comb = layer_pass(ch, "Combined")
    assert np.isfinite(comb).all()
    assert comb.mean() > 1e-3, "cancelled render lost its image"


def test_render_after_cancel_is_not_cancelled(empty_scene):
    """A stale cancel request must not kill the next render."""
    scene = lit_box_scene(empty_scene, size=16, samples=3)
    final_render.request_cancel()  # e.g. Esc pressed after the previous render ended
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    assert final_render.LAST_STATS[-1]["spp"] == 3 and not final_render.LAST_STATS[-1]["cancelled"]
    assert np.isfinite(layer_pass(ch, "Combined")).all()


def test_repeated_cancel_does_not_leak(empty_scene, tmp_path):
    scene = lit_box_scene(empty_scene, size=48)
    path = str(tmp_path / "c.exr")
    _, wall = render_cancelled(scene, after=0.3, path=path)  # warm-up: allocators, caches
    assert wall < 8 and final_render.LAST_STATS[-1]["cancelled"] is True, \
        f"cancel did not stop the render ({wall:.1f} s)"
    before = rss_bytes()
    for i in range(5):
        _, wall = render_cancelled(scene, after=0.3, path=path)
        assert wall < 8, f"cancel #{i} took {wall:.1f} s"
        assert final_render.LAST_STATS[-1]["cancelled"] is True
    growth = rss_bytes() - before
    assert growth < 200 * 2 ** 20, f"RSS grew by {growth / 2**20:.0f} MB over 5 cancelled renders"


# --- bad input ----------------------------------------------------------------------------------

def test_camera_only_renders_world_colour(empty_scene):
    scene = small(empty_scene)
    msb.camera((0, -5, 1), (0, 0, 1))
    set_world_color(scene, (0.2, 0.4, 0.6))
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    comb = layer_pass(ch, "Combined", chans="RGBA")
    assert np.isfinite(comb).all()
    np.testing.assert_allclose(comb[..., :3], np.broadcast_to((0.2, 0.4, 0.6), comb[..., :3].shape), rtol=1e-3)
    st = final_render.LAST_STATS[-1]
    assert st["triangles"] == 0 and st["spp"] == 2


def test_no_lights_black_with_warning(empty_scene):
    scene = small(empty_scene)
    msb.camera((0, -5, 1), (0, 0, 1))
    msb.box("Box", (-1, -1, 0), (1, 1, 2), msb.material("White"))
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    comb = layer_pass(ch, "Combined")
    assert np.isfinite(comb).all()
    assert comb.max() == 0.0, "a scene without lights should be black"
    warnings = final_render.LAST_STATS[-1]["warnings"]
    assert any("light" in w.lower() for w in warnings), warnings


def test_nan_vertices_and_degenerate_triangles(empty_scene):
    scene = small(empty_scene)
    msb.camera((0, -6, 1), (0, 0, 1))
    msb.light("Lamp", 'POINT', (0, -3, 3), energy=300.0)
    nan, inf = float("nan"), float("inf")
    verts = [(-1, 0, 0), (1, 0, 0), (0, 0, 2),          # 0-2: one good triangle
             (nan, 0, 1), (inf, 0, 0),                   # 3-4: non-finite vertices
             (2, 0, 0), (3, 0, 0), (4, 0, 0),           # 5-7: collinear
             (-2, 0, 1), (-2, 0, 1)]                     # 8-9: coincident
    faces = [(0, 1, 2), (3, 1, 2), (0, 4, 2), (3, 4, 1),  # 3 triangles touching NaN/Inf
             (5, 6, 7), (8, 9, 0)]                       # zero-area triangles
    msb.mesh_object("Broken", verts, faces, msb.material("Grey"))
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    comb = layer_pass(ch, "Combined", chans="RGBA")
    assert np.isfinite(comb).all(), "non-finite geometry leaked into the image"
    assert comb[..., :3].max() > 0, "the valid triangle should be lit"
    warnings = final_render.LAST_STATS[-1]["warnings"]
    hits = [re.search(r"skipped (\d+) triangles", w) for w in warnings]
    counts = [int(m.group(1)) for m in hits if m]
    assert counts, f"no warning about skipped triangles: {warnings}"
    assert counts[0] >= 3, f"3 triangles use non-finite vertices, warning says {counts[0]}"


def test_zero_size_area_light(empty_scene):
    scene = lit_box_scene(empty_scene)
    msb.light("Tiny", 'AREA', (1, -2, 3), energy=100.0, size=0.0)
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    comb = layer_pass(ch, "Combined")
    assert np.isfinite(comb).all() and comb.mean() > 0
    warnings = final_render.LAST_STATS[-1]["warnings"]
    assert any("Tiny" in w and "zero size" in w for w in warnings), warnings
    assert final_render.LAST_STATS[-1]["lights"] == 1  # only the valid lamp


def test_zero_pixel_resolution_refused(empty_scene):
    scene = lit_box_scene(empty_scene)
    scene.render.resolution_x = scene.render.resolution_y = 4
    scene.render.resolution_percentage = 1  # 0.04 px
    # Blender itself refuses this before calling the engine ("Image too small").
    with pytest.raises(RuntimeError, match=r"(?i)resolution|too small"):
        render_to_exr(scene)
    # The engine's own guard (reached e.g. through border renders) names the resolution.
    with pytest.raises(RuntimeError, match=r"(?i)resolution 0x0"):
        final_render.check_resolution(0, 0, scene.vxpg)


def test_huge_resolution_refused_without_allocating(empty_scene):
    scene = lit_box_scene(empty_scene)
    scene.render.resolution_x = scene.render.resolution_y = 16384
    scene.render.resolution_percentage = 100
    peak0 = peak_rss_bytes()
    t0 = time.perf_counter()
    with pytest.raises(RuntimeError, match=r"(?i)memory") as err:
        render_to_exr(scene)
    assert "16384" in str(err.value)
    assert time.perf_counter() - t0 < 10
    grew = peak_rss_bytes() - peak0
    assert grew < 1024 * 2 ** 20, f"refused render still raised peak RSS by {grew / 2**20:.0f} MB"
    # and the engine still works afterwards
    scene.render.resolution_x = scene.render.resolution_y = 16
    ch = render_to_exr(scene)
    assert np.isfinite(layer_pass(ch, "Combined")).all()


def test_unsupported_shader_node_warns_once_per_material(empty_scene):
    scene = lit_box_scene(empty_scene, size=24)
    noisy = msb.material("Noisy", "principled", color=(0.5, 0.2, 0.1))
    nt = noisy.node_tree
    noise = nt.nodes.new("ShaderNodeTexMagic")
    nt.links.new(noise.outputs["Color"], nt.nodes["Principled BSDF"].inputs["Base Color"])
    toon = bpy.data.materials.new("Toony")
    toon.use_nodes = True
    tt = toon.node_tree
    tt.nodes.clear()
    out = tt.nodes.new("ShaderNodeOutputMaterial")
    tt.links.new(tt.nodes.new("ShaderNodeBsdfToon").outputs[0], out.inputs["Surface"])
    msb.box("NoisyA", (-3, -1, 0), (-2, 0, 1), noisy)
    msb.box("NoisyB", (2, -1, 0), (3, 0, 1), noisy)   # same material, second object
    msb.box("ToonA", (-3, -2, 1.5), (-2, -1, 2.5), toon)
    msb.box("ToonB", (2, -2, 1.5), (3, -1, 2.5), toon)
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    assert np.isfinite(layer_pass(ch, "Combined")).all()
    st = final_render.LAST_STATS[-1]
    assert st["spp"] == 2
    warnings = st["warnings"]
    noisy_w = [w for w in warnings if "'Noisy'" in w]
    toon_w = [w for w in warnings if "'Toony'" in w]
    assert len(noisy_w) == 1, warnings
    assert len(toon_w) == 1, warnings
    assert "ShaderNodeTexMagic" in noisy_w[0] or "Magic" in noisy_w[0]
    assert "ShaderNodeBsdfToon" in toon_w[0] or "Toon" in toon_w[0]
    assert not any("'White'" in w for w in warnings)


def _math_chain(nt, n):
    prev = nt.nodes.new("ShaderNodeValue")
    prev.outputs[0].default_value = 0.5
    for _ in range(n):
        m = nt.nodes.new("ShaderNodeMath")
        m.operation = 'MULTIPLY'
        m.inputs[1].default_value = 1.0
        nt.links.new(prev.outputs[0], m.inputs[0])
        prev = m
    return prev


def _math_tree(nt, leaves):
    """A balanced tree of Math Add nodes over `leaves` Value nodes: many nodes, little depth."""
    level = []
    for i in range(leaves):
        v = nt.nodes.new("ShaderNodeValue")
        v.outputs[0].default_value = 0.5 / leaves * (1 + i % 3)
        level.append(v)
    while len(level) > 1:
        nxt = []
        for a, b in zip(level[::2], level[1::2]):
            m = nt.nodes.new("ShaderNodeMath")
            m.operation = 'ADD'
            nt.links.new(a.outputs[0], m.inputs[0])
            nt.links.new(b.outputs[0], m.inputs[1])
            nxt.append(m)
        level = nxt + ([level[-1]] if len(level) % 2 else [])
    return level[0]


def test_materials_the_core_cannot_take_fall_back_alone(empty_scene):
    """Found broken: a 300-node Math chain on one box failed the whole render (ValueError: shader
    graph has too many nodes; RecursionError under Blender 4.5's Python) without naming the
    material. Now that material alone falls back, named in a warning: the deep chain to its
    viewport colour, a wide graph over the core's node limit to grey."""
    scene = lit_box_scene(empty_scene, size=24)
    deep = msb.material("Deep", "principled", color=(0.5, 0.5, 0.5))
    nt = deep.node_tree
    nt.links.new(_math_chain(nt, 300).outputs[0], nt.nodes["Principled BSDF"].inputs["Roughness"])
    wide = msb.material("Wide", "principled", color=(0.5, 0.5, 0.5))
    nt = wide.node_tree
    nt.links.new(_math_tree(nt, 300).outputs[0], nt.nodes["Principled BSDF"].inputs["Roughness"])
    msb.box("DeepBox", (2, -1, 0), (3, 0, 1), deep)
    msb.box("WideBox", (-3, -1, 0), (-2, 0, 1), wide)
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    st = final_render.LAST_STATS[-1]
    assert st["spp"] == 2 and np.isfinite(layer_pass(ch, "Combined")).all()
    w = st["warnings"]
    assert any("'Deep'" in x and "nested more than" in x for x in w), w
    assert any("'Wide'" in x and "too many nodes" in x for x in w), w
    assert layer_pass(ch, "Combined").mean() > 1e-3  # the rest of the scene rendered


def _stacked_bumps(nt, k):
    """k Bump nodes, each bumping the previous one's normal with a height that also reads that
    normal (Separate XYZ): every Bump sits inside the next one's height graph."""
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 7.0
    prev = None
    for _ in range(k):
        bump = nt.nodes.new("ShaderNodeBump")
        bump.inputs["Strength"].default_value = 0.3
        if prev is None:
            nt.links.new(noise.outputs["Fac"], bump.inputs["Height"])
        else:
            sep = nt.nodes.new("ShaderNodeSeparateXYZ")
            add = nt.nodes.new("ShaderNodeMath")
            nt.links.new(prev.outputs["Normal"], sep.inputs[0])
            nt.links.new(noise.outputs["Fac"], add.inputs[0])
            nt.links.new(sep.outputs["Z"], add.inputs[1])
            nt.links.new(add.outputs[0], bump.inputs["Height"])
            nt.links.new(prev.outputs["Normal"], bump.inputs["Normal"])
        prev = bump
    return prev


def test_stacked_bumps_cost_linear_time():
    """Found broken: each Bump re-evaluated every node before its height input, Bumps included,
    so 12 stacked Bumps cost ~3^12 graph evaluations per shading point (a hang). Now 12 cost about
    12 times one."""
    times = {}
    for k in (1, 12, 1):  # one Bump twice: the first render of the process pays for set-up
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = 'VXPG'
        lit_box_scene(scene, size=32, samples=8)
        mat = msb.material("Bumps", "principled", color=(0.5, 0.5, 0.5))
        nt = mat.node_tree
        nt.links.new(_stacked_bumps(nt, k).outputs["Normal"], nt.nodes["Principled BSDF"].inputs["Normal"])
        msb.box("Bumpy", (-3, -3, 0), (3, 3, 0.5), mat)
        del final_render.LAST_STATS[:]
        ch = render_to_exr(scene)
        st = final_render.LAST_STATS[-1]
        assert np.isfinite(layer_pass(ch, "Combined")).all() and not st["warnings"], st["warnings"]
        times[k] = min(times.get(k, 1e9), st["wall_seconds"] - st["scene_seconds"])
    assert times[12] < 30 * times[1] + 0.5, times


@pytest.mark.parametrize("bad", [float("inf"), float("nan")])
def test_non_finite_transforms_skip_the_object_or_light(empty_scene, bad):
    scene = lit_box_scene(empty_scene, size=24)
    white = bpy.data.materials["White"]
    broken = msb.box("Broken", (2, -1, 0), (3, 0, 1), white)
    broken.scale = (bad, 1.0, 1.0)
    lamp = msb.light("BadLamp", 'POINT', (0, -2, 3), energy=100.0)
    lamp.location = (bad, 0.0, 3.0)
    del final_render.LAST_STATS[:]
    ch = render_to_exr(scene)
    st = final_render.LAST_STATS[-1]
    img = layer_pass(ch, "Combined")
    assert np.isfinite(img).all() and img.mean() > 1e-3
    w = st["warnings"]
    assert any("'Broken'" in x and "non-finite transform" in x for x in w), w
    assert any("'BadLamp'" in x and "non-finite transform" in x for x in w), w
    # The viewport too, then a view change (orbit): no crash, an image.
    from addon.viewport import ViewportSession
    s = ViewportSession(2)
    try:
        dg = bpy.context.evaluated_depsgraph_get()
        s.update(dg)
        s.set_view_from_scene_camera(dg, 24, 24)
        f = s.wait(samples=1, timeout=120)
        assert f is not None and np.isfinite(f.pixels).all() and not s.status()["error"]
        view = dict(s.view)
        view["cam_to_world"] = [row[:] for row in view["cam_to_world"]]
        view["cam_to_world"][0][3] += 0.3
        s.set_view(view)
        f = s.wait(samples=1, timeout=120)
        assert f is not None and np.isfinite(f.pixels).all() and not s.status()["error"]
    finally:
        s.free()


@pytest.mark.parametrize("far", ["vertex_1e20", "instance_scaled_1e10"])
def test_huge_coordinates_keep_the_image_and_the_lights(empty_scene, far):
    """A stray vertex at 1e20 or an object scaled by 1e10 far away stretches the scene's bounds
    (light tree, ray offsets, the guide's grid, Bump's step): the lit box must still render as it
    does without it (image mean within 5 %, 16 spp, same seed), finite everywhere."""
    def render():
        del final_render.LAST_STATS[:]
        img = layer_pass(render_to_exr(scene), "Combined")
        assert np.isfinite(img).all()
        return img.mean()

    scene = lit_box_scene(empty_scene, size=32, samples=16)
    scene.vxpg.use_guiding = True
    base = render()
    white = bpy.data.materials["White"]
    if far == "vertex_1e20":
        me = bpy.data.meshes.new("Far")
        me.from_pydata([(1e20, 0, 0), (1e20, 1, 0), (1e20, 0, 1)], [], [(0, 1, 2)])
        me.materials.append(white)
        scene.collection.objects.link(bpy.data.objects.new("Far", me))
    else:
        big = msb.box("Big", (-0.5, -0.5, -0.5), (0.5, 0.5, 0.5), white)
        big.location = (1e12, 0, 0)
        big.scale = (1e10, 1e10, 1e10)
    got = render()
    assert abs(got - base) < 0.05 * base, (got, base)


def test_no_camera_refused(empty_scene):
    scene = small(empty_scene)
    msb.box("Box", (-1, -1, 0), (1, 1, 2), msb.material("White"))
    msb.light("Lamp", 'POINT', (0, -3, 3), energy=100.0)
    assert scene.camera is None
    with pytest.raises(RuntimeError, match=r"(?i)camera"):
        render_to_exr(scene)


def test_unknown_render_setting_is_an_error_naming_it():
    """Every key of the settings dict must be one the core reads: a misspelt or retired setting
    fails with its name instead of rendering with a silent default; the add-on's dict is read
    whole (no key left over) and bad enum values name the choices."""
    import helpers
    import vxpg_core
    scn, base = helpers.exported_sample("cornell_box", 8, 8)
    vxpg_core.Renderer(scn, base, 1)  # everything settings_dict sends is a known setting
    with pytest.raises(ValueError, match="unknown render setting 'guiding_resoluton'"):
        vxpg_core.Renderer(scn, dict(base, guiding_resoluton=32), 1)
    with pytest.raises(ValueError, match="guiding_mis must be one of 'POWER', 'BALANCE', not 'MAX'"):
        vxpg_core.Renderer(scn, dict(base, guiding_mis="MAX"), 1)
    r = vxpg_core.InteractiveRenderer(1)
    with pytest.raises(ValueError, match="unknown render setting 'samples_per_pass'"):
        r.start(scn, dict(base, samples_per_pass=4), {}, 1, 4)  # settings are read first
    r.stop()


def test_dropping_a_running_interactive_renderer_does_not_deadlock():
    """Found broken (a hang): the render thread released its job's scene, whose last reference from
    Python needs the GIL, while the destructor joined it holding the GIL. In a fresh process with
    a timeout: start a viewport job, drop the renderer and its scene without stop()."""
    from helpers import run_child
    assert run_child("""
        import gc, time
        import helpers, vxpg_core
        from addon.export import ExportReport
        from addon.export.camera import camera_dict
        scn, settings = helpers.exported_sample("cornell_box", 32, 32)
        cam = camera_dict(bpy.context.evaluated_depsgraph_get(), 32, 32, ExportReport())
        ir = vxpg_core.InteractiveRenderer(2)
        ir.start(scn, settings, cam, 1, 0, False)
        time.sleep(0.5)
        assert ir.status()["running"]
        del ir, scn
        gc.collect()
        print("RESULT dropped", flush=True)
    """, timeout=120) == ["dropped"]


def test_binding_rejects_indices_out_of_range():
    """Found unchecked: graph references of closure parameters and emission, and the material ids
    of instances, were used as array indices while shading. Now each is refused with its value."""
    import vxpg_core
    scn = vxpg_core.Scene()
    const = {"op": "CONST", "p": [0.5, 0.5, 0.5, 1.0]}
    with pytest.raises(ValueError, match="refers to node 5 of a 0-node graph"):
        scn.add_material({"front": {"closures": [{"kind": "diffuse", "base": {"ref": 5}}]}})
    with pytest.raises(ValueError, match="emission refers to node 2 of a 2-node graph"):
        scn.add_material({"front": {"closures": [], "emission": {"ref": 2}}, "graph": {"nodes": [const, const]}})
    with pytest.raises(ValueError, match="graph reference 70000 out of range"):  # int16 would wrap it to 4464
        scn.add_material({"front": {"closures": [{"kind": "diffuse", "roughness": {"ref": 70000}}]}})
    ok = scn.add_material({"front": {"closures": [{"kind": "diffuse", "base": {"ref": 1}}]},
                           "graph": {"nodes": [const, const]}})
    mesh = scn.add_mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32), np.array([[0, 1, 2]], np.uint32))
    scn.add_instance(mesh, np.eye(4, dtype=np.float32), [ok + 7])
    with pytest.raises(ValueError, match=f"instance 0 uses material {ok + 7} of {ok + 1}"):
        scn.commit()
    # Found by make sanitize (ASan): triangles of a mesh without vertices were kept with their
    # indices set to 0, and the guide read vertex 0 of an empty array. Now they are dropped.
    empty = scn.add_mesh(np.zeros((0, 3), np.float32), np.array([[0, 1, 2], [2, 1, 0]], np.uint32))
    assert scn.bad_triangles == 2 and empty >= 0
    # Test hooks index rows of arrays and 3-vectors: wrong shapes are refused, not read past.
    with pytest.raises(TypeError):
        vxpg_core._core.box_sample([0, 0, 0], [1, 1, 1], [2, 2], np.zeros((4, 3), np.float32))
    with pytest.raises(TypeError):
        vxpg_core._core.box_sample([0, 0, 0], [1, 1, 1], [2, 2, 2], np.zeros((4, 2), np.float32))
    assert vxpg_core._core.box_sample([0, 0, 0], [1, 1, 1], [2, 2, 2], np.zeros((4, 3), np.float32)) is not None


def test_addon_defaults_are_the_core_defaults():
    """One set of defaults: what the add-on sends for a new scene is what the core assumes for an
    absent key (vxpg_core._core.default_settings reads them from the native structs)."""
    import vxpg_core
    scene = bpy.data.scenes.new("Defaults")
    try:
        sent = final_render.settings_dict(scene, scene.vxpg)
        core = vxpg_core._core.default_settings()
        assert set(sent) <= set(core), f"keys the core does not know: {set(sent) - set(core)}"
        differ = {k: (v, core[k]) for k, v in sent.items()
                  if (abs(v - core[k]) > 1e-6 if isinstance(v, float) else v != core[k])}
        assert not differ, f"add-on default vs core default: {differ}"
    finally:
        bpy.data.scenes.remove(scene)


def test_worker_thread_exceptions_reach_the_caller():
    """A C++ exception in a worker std::thread used to call std::terminate (Blender dies); now
    the first one is rethrown on the calling thread as a Python exception."""
    import vxpg_core
    assert vxpg_core._core._parallel_for_raises(2, -1) == 1000
    with pytest.raises(RuntimeError, match="worker failed at item 500"):
        vxpg_core._core._parallel_for_raises(2, 500)
    with pytest.raises(RuntimeError, match="worker failed at item 3"):
        vxpg_core._core._parallel_for_raises(1, 3)
