"""Depth of field and panoramic cameras against Cycles, rendered in the same test run.

The scenes are emission-only checkers (no lights; a black world, grey for the panoramas), so the
only noise is the pixel filter and the lens: every pixel is a pure geometric average, and VXPG and
Cycles must agree on where each checker lands and how much it is blurred. Each comparison checks the image mean (2 %)
and 8x8-block means over independent seeds with a Welch test (Bonferroni-corrected, with a small
floor on the standard error for blocks that are exactly flat in both renderers)."""
import math

import bpy
import numpy as np
import pytest
from mathutils import Vector

from addon import final_render
from helpers import msb, render_combined

RES = (128, 64)
SEEDS = (1, 2, 3, 4)
SPP = 16


# --- scene building ------------------------------------------------------------------------------

def emission(name, color, strength=1.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1)
    em.inputs["Strength"].default_value = strength
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    return m


def checker(name, center, size, colors, n=4):
    """An n x n checkerboard of emissive squares, `size` wide, centred at `center` and facing the
    origin (where the cameras sit); alternate squares are white and `colors`."""
    s = size / n
    verts, faces, which = [], [], []
    for i in range(n):
        for j in range(n):
            x0, z0 = -size / 2 + i * s, -size / 2 + j * s
            b = len(verts)
            verts += [(x0, 0, z0), (x0 + s, 0, z0), (x0 + s, 0, z0 + s), (x0, 0, z0 + s)]
            faces.append((b, b + 1, b + 2, b + 3))
            which.append((i + j) % 2)
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    me.materials.append(emission(name + "_white", (0.9, 0.9, 0.9)))
    me.materials.append(emission(name + "_color", colors))
    for p, k in zip(me.polygons, which):
        p.material_index = k
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = center
    # local +Y (the checker's normal) points away from the origin, local +Z stays up
    ob.rotation_euler = Vector(center).to_track_quat('Y', 'Z').to_euler()
    return ob


def base_scene(res=RES):
    scene = msb.reset()  # black world, no lights
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.vxpg.max_bounces = 1
    return scene


def dof_scene(res=RES, ortho=False):
    """Camera at the origin looking down +Y: checkers at 2 m (left), 4 m (centre) and 10 m (right),
    each a quarter of the frame wide (50 mm perspective, or orthographic 6 m wide), focused at 4 m."""
    scene = base_scene(res)
    if ortho:
        sizes, xs = (1.5, 1.5, 1.5), (-2.0, 0.0, 2.0)
    else:
        sizes, xs = (0.36, 0.72, 1.8), (-0.48, 0.0, 2.4)
    for name, y, size, x, color in zip(("near", "mid", "far"), (2.0, 4.0, 10.0), sizes, xs,
                                       ((0.9, 0.1, 0.1), (0.1, 0.8, 0.1), (0.1, 0.2, 0.9))):
        checker(name, (x, y, 0.0), size, color)
    cam = msb.camera((0, 0, 0), (0, 1, 0), lens=50.0)
    cam.data.dof.use_dof = True
    cam.data.dof.focus_distance = 4.0
    if ortho:
        cam.data.type = 'ORTHO'
        cam.data.ortho_scale = 6.0
        cam.data.dof.aperture_fstop = 1.0  # orthographic lens radius is 1/(2 f-stop) = 0.5 scene units
    else:
        cam.data.dof.aperture_fstop = 0.2  # 12.5 cm lens radius: blur of several pixels at 2 m and 10 m
    return scene, cam


RING_COLORS = [(0.9, 0.1, 0.1), (0.9, 0.6, 0.1), (0.6, 0.9, 0.1), (0.1, 0.9, 0.3), (0.1, 0.8, 0.9),
               (0.1, 0.3, 0.9), (0.5, 0.1, 0.9), (0.9, 0.1, 0.6), (0.9, 0.9, 0.2), (0.2, 0.9, 0.9)]


def pano_scene(res=RES):
    """Differently coloured checkers all around the camera (8 azimuths at the horizon, two above
    and below the view direction), so any mirroring or rotation of a panorama shows."""
    scene = base_scene(res)
    msb.set_world(0.25)  # rays that miss everything are grey; only pixels without a ray are black
    k = 0
    for i in range(8):
        a = i * math.pi / 4
        checker(f"ring{i}", (3.0 * math.sin(a), 3.0 * math.cos(a), 0.0), 1.6, RING_COLORS[k])
        k += 1
    for el, x in ((0.9, 0.8), (-0.9, -0.8)):
        checker(f"tilt{k}", (x, 3.0 * math.cos(el), 3.0 * math.sin(el)), 1.2, RING_COLORS[k])
        k += 1
    cam = msb.camera((0, 0, 0), (0, 1, 0), lens=50.0)
    cam.data.type = 'PANO'
    return scene, cam


# --- comparisons ---------------------------------------------------------------------------------

def renders(scene, engine, seeds=SEEDS, spp=SPP):
    return [render_combined(scene, engine, samples=spp, seed=s) for s in seeds]


def block_means(img, b):
    h, w = img.shape[0] // b * b, img.shape[1] // b * b
    return img[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3))


def block_welch(a_runs, b_runs, b=8, alpha=0.01):
    """Per-block Welch t statistics (as helpers.two_sample_block_test), with a floor on the standard
    error: blocks that no sample ray leaves (flat inside a checker square) have zero variance in
    both renderers, and float rounding alone must not count as a difference there."""
    from scipy.stats import t as tdist
    A = np.stack([block_means(x, b) for x in a_runs])
    B = np.stack([block_means(x, b) for x in b_runs])
    na, nb = len(A), len(B)
    va, vb = A.var(axis=0, ddof=1) / na, B.var(axis=0, ddof=1) / nb
    floor = 2e-3 * np.maximum(A.mean(0), B.mean(0)) + 1e-4
    t = np.abs(A.mean(0) - B.mean(0)) / np.sqrt(va + vb + floor ** 2)
    dof = np.maximum((va + vb) ** 2 / (va ** 2 / (na - 1) + vb ** 2 / (nb - 1) + 1e-30), 1.0)
    crit = tdist.ppf(1 - alpha / (2 * t.size), dof)
    return t, crit


def assert_matches_cycles(vx, cy, what, b=8):
    mv = np.mean([x.reshape(-1, 3).mean(0) for x in vx], axis=0)
    mc = np.mean([x.reshape(-1, 3).mean(0) for x in cy], axis=0)
    assert mc.min() > 1e-3, f"{what}: Cycles rendered (almost) nothing: {mc}"
    assert np.all(np.abs(mv / mc - 1) < 0.02), f"{what}: VXPG mean {mv} vs Cycles {mc}"
    t, crit = block_welch(vx, cy, b=b)
    bad = np.argwhere(t > crit)
    assert len(bad) == 0, (f"{what}: {len(bad)} of {t.size} block channels differ from Cycles; worst t "
                           f"{t.max():.1f} (crit {crit.flat[np.argmax(t)]:.1f}) at block {np.unravel_index(np.argmax(t), t.shape)}")
    return mv, mc


def luminance(img):
    return img[..., :3] @ np.array([0.2126, 0.7152, 0.0722])


def edge_strength(img, sharp, cols=slice(None)):
    """How much of the sharp image's edges `img` keeps over the columns `cols`: the projection of
    img's luminance gradient onto the sharp one's (1 = as sharp, 0 = edges gone). Noise is zero-mean
    and uncorrelated with the edges, so unlike a plain gradient energy it does not look sharp."""
    gi, gs = [np.gradient(luminance(x)[:, cols]) for x in (img, sharp)]
    return float(sum((a * b).sum() for a, b in zip(gi, gs)) / sum((b * b).sum() for b in gs))


# Image columns of the three DOF checkers at 128 px: each is 32 px wide, centred at 21, 64 and 107.
NEAR, MID, FAR = slice(0, 43), slice(43, 86), slice(86, 128)


def sharpness(img, pinhole):
    """Edge strength of each DOF checker relative to the pinhole render."""
    return {k: edge_strength(img, pinhole, c) for k, c in (("near", NEAR), ("mid", MID), ("far", FAR))}


# --- depth of field ------------------------------------------------------------------------------

def test_dof_disk_matches_cycles():
    scene, cam = dof_scene()
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, "round aperture")
    cam.data.dof.use_dof = False
    pin = render_combined(scene, 'VXPG', samples=SPP, seed=1)
    sv, sc = sharpness(np.mean(vx, axis=0), pin), sharpness(np.mean(cy, axis=0), pin)
    # In focus stays sharp, 2 m and 10 m are blurred; and by the same amount as in Cycles.
    assert sv["mid"] > 0.9, sv
    assert sv["near"] < 0.4 and sv["far"] < 0.55, sv
    for k in sv:
        assert abs(sv[k] - sc[k]) < 0.05, (k, sv, sc)


def test_dof_polygon_anamorphic_bokeh_matches_cycles():
    """A small bright square far out of focus images the aperture itself: a rotated pentagon,
    squeezed 2x horizontally (aperture_ratio 2), must land on the same pixels as in Cycles."""
    scene = base_scene((96, 80))
    cam = msb.camera((0, 0, 0), (0, 1, 0), lens=50.0)
    h = 0.015  # 8 px wide at 0.5 m; its bokeh is ~29 px tall and ~15 px wide
    msb.quad("dot", (-h, 0.5, -h), (h, 0.5, -h), (h, 0.5, h), (-h, 0.5, h), emission("dot", (1, 1, 1), 50.0))
    d = cam.data.dof
    d.use_dof, d.focus_distance, d.aperture_fstop = True, 4.0, 0.2
    d.aperture_blades, d.aperture_rotation, d.aperture_ratio = 5, 0.4, 2.0
    # More samples than elsewhere: the image mean is the fraction of rays that find the small square.
    vx, cy = renders(scene, 'VXPG', spp=128), renders(scene, 'CYCLES', spp=128)
    assert_matches_cycles(vx, cy, "pentagon bokeh", b=4)

    def moments(img):  # centroid and second moments of the bokeh's luminance
        w = luminance(img)
        yy, xx = np.mgrid[:w.shape[0], :w.shape[1]]
        m = w.sum()
        cx, cy_ = (w * xx).sum() / m, (w * yy).sum() / m
        return np.array([cx, cy_, (w * (xx - cx) ** 2).sum() / m, (w * (yy - cy_) ** 2).sum() / m])
    mv, mc = moments(np.mean(vx, axis=0)), moments(np.mean(cy, axis=0))
    assert mv[3] > 2.5 * mv[2], f"anamorphic squeeze missing: var x {mv[2]:.1f}, var y {mv[3]:.1f}"
    np.testing.assert_allclose(mv, mc, rtol=0.05, atol=0.5, err_msg="bokeh centroid / moments differ from Cycles")

    def support(img):  # the bokeh's footprint: above half its (3x3-smoothed) plateau brightness
        w = luminance(img)
        w = sum(np.roll(np.roll(w, i, 0), j, 1) for i in (-1, 0, 1) for j in (-1, 0, 1)) / 9
        return w > 0.5 * np.percentile(w[w > 0], 90)
    sv, sc = support(np.mean(vx, axis=0)), support(np.mean(cy, axis=0))
    # The bokeh is centred in the frame; this pentagon is not symmetric under an up-down flip, so
    # a mirrored or unrotated polygon would differ from Cycles by about as much as the flip does.
    diff, flip = np.count_nonzero(sv != sc), np.count_nonzero(sc != sc[::-1])
    assert flip > 0.1 * sc.sum(), "test set-up: the rotated pentagon should not be flip-symmetric"
    assert diff < 0.3 * flip and diff < 0.08 * sc.sum(), f"bokeh footprint: {diff} px differ (flip: {flip})"


def test_dof_orthographic_matches_cycles():
    scene, cam = dof_scene(ortho=True)
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, "orthographic DOF")
    cam.data.dof.use_dof = False
    pin = render_combined(scene, 'VXPG', samples=SPP, seed=1)
    sv, sc = sharpness(np.mean(vx, axis=0), pin), sharpness(np.mean(cy, axis=0), pin)
    # Lens rays converge at the focal plane: a plain shift of parallel rays would blur all three.
    assert sv["mid"] > 0.85 and sv["near"] < 0.5 and sv["far"] < 0.3, sv
    for k in sv:
        assert abs(sv[k] - sc[k]) < 0.05, (k, sv, sc)


def test_focus_object_selects_the_sharp_checker():
    """focus_object overrides the distance; Cycles measures it along the view axis, so an empty
    off to the side at the mid checker's depth focuses on the mid checker."""
    scene, cam = dof_scene()
    cam.data.dof.use_dof = False
    pin = render_combined(scene, 'VXPG', samples=SPP, seed=1)
    cam.data.dof.use_dof = True
    cam.data.dof.focus_distance = 100.0  # must be ignored while a focus object is set
    cam.data.dof.focus_object = bpy.data.objects["near"]
    s_near = sharpness(render_combined(scene, 'VXPG', samples=SPP, seed=1), pin)
    cam.data.dof.focus_object = bpy.data.objects["far"]
    s_far = sharpness(render_combined(scene, 'VXPG', samples=SPP, seed=1), pin)
    assert s_near["near"] > 0.85 and s_near["mid"] < 0.6 and s_near["far"] < 0.5, s_near
    assert s_far["far"] > 0.85 and s_far["mid"] < 0.8 and s_far["near"] < 0.4, s_far

    side = bpy.data.objects.new("focus_here", None)
    scene.collection.objects.link(side)
    side.location = (3.0, 4.0, 1.0)  # 4 m along the view axis, 5.1 m away
    cam.data.dof.focus_object = side
    vx, cy = renders(scene, 'VXPG', seeds=SEEDS[:3]), renders(scene, 'CYCLES', seeds=SEEDS[:3])
    assert_matches_cycles(vx, cy, "focus object off axis")
    s_side = sharpness(np.mean(vx, axis=0), pin)
    assert s_side["mid"] > 0.9, s_side


# --- panoramic cameras ---------------------------------------------------------------------------

def test_equirectangular_matches_cycles():
    scene, cam = pano_scene()
    cam.data.panorama_type = 'EQUIRECTANGULAR'  # full sphere: every checker, including behind
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, "equirectangular")


def test_equirectangular_range_matches_cycles():
    scene, cam = pano_scene()
    d = cam.data
    d.panorama_type = 'EQUIRECTANGULAR'
    d.longitude_min, d.longitude_max, d.latitude_min, d.latitude_max = -2.0, 1.1, -0.8, 1.2
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, "equirectangular sub-range")


def fisheye_radius(d, res=RES):
    """Per pixel centre: its distance from the image centre relative to the fisheye circle's
    radius (> 1 outside), and the circle's smallest radius in pixels (Cycles' projection.h)."""
    w, h = res
    u = (np.arange(w) + 0.5) / w - 0.5
    v = (np.arange(h) + 0.5) / h - 0.5
    uu, vv = np.meshgrid(u, v)
    if d.panorama_type == 'FISHEYE_EQUIDISTANT':  # an ellipse filling the frame ([0,1]^2 coordinates)
        return np.hypot(2 * uu, 2 * vv), min(w, h) / 2
    sw, sh = d.sensor_width, d.sensor_width * h / w  # AUTO fit of a landscape frame
    rmax = 2 * d.fisheye_lens * math.sin(d.fisheye_fov / 4)
    return np.hypot(uu * sw, vv * sh) / rmax, rmax / sw * w


@pytest.mark.parametrize("ptype, fov, lens", [("FISHEYE_EQUIDISTANT", 3.0, 10.5), ("FISHEYE_EQUISOLID", 3.6, 6.0)])
def test_fisheye_matches_cycles(ptype, fov, lens):
    scene, cam = pano_scene()
    d = cam.data
    d.panorama_type, d.fisheye_fov, d.fisheye_lens = ptype, fov, lens
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, ptype)
    # Outside the image circle (by more than the pixel filter's reach) there is no ray at all:
    # exactly black, while rays inside that miss the checkers see the grey world.
    r, r_px = fisheye_radius(d)
    outside, inside = r > 1 + 1.5 / r_px, r < 1 - 1.5 / r_px
    assert outside.sum() > 500 and inside.sum() > 2000, "test set-up: circle and corners both in frame"
    for name, imgs in (("VXPG", vx), ("Cycles", cy)):
        stack = np.stack(imgs)
        assert np.all(stack[:, outside] == 0), f"{name} rendered light outside the fisheye circle"
        assert np.all(stack[:, inside].max(axis=-1) > 0.2), f"{name} has black pixels inside the circle"


def test_panorama_with_dof_matches_cycles():
    scene, cam = pano_scene()
    d = cam.data
    d.panorama_type, d.fisheye_fov = 'FISHEYE_EQUIDISTANT', 3.0
    d.dof.use_dof, d.dof.focus_distance, d.dof.aperture_fstop = True, 1.0, 0.1
    vx, cy = renders(scene, 'VXPG'), renders(scene, 'CYCLES')
    assert_matches_cycles(vx, cy, "fisheye with DOF")
    d.dof.use_dof = False
    pin = render_combined(scene, 'VXPG', samples=SPP, seed=1)
    assert edge_strength(np.mean(vx, axis=0), pin) < 0.7, "a fisheye focused at 1 m should blur the checkers at 3 m"


def test_unsupported_panorama_warns_and_renders_perspective():
    scene, cam = pano_scene()
    cam.data.panorama_type = 'MIRRORBALL'
    mirror = render_combined(scene, 'VXPG', samples=4, seed=1)
    warnings = final_render.LAST_STATS[-1]["warnings"]
    assert any("MIRRORBALL" in w and "perspective" in w for w in warnings), warnings
    cam.data.type = 'PERSP'
    persp = render_combined(scene, 'VXPG', samples=4, seed=1)
    np.testing.assert_array_equal(mirror, persp)
