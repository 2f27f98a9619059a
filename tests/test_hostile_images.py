"""Images from .blend files of unknown origin: corrupt, truncated, lying or oversized PNG/BMP/TGA
files (packed and external) give a warning naming the image and a fallback, never a crash, never
unbounded memory, and the same texels every time they are loaded."""
import io
import os
import struct
import zlib

import bpy
import numpy as np
import pytest
from PIL import Image

import vxpg_core
from addon.export import ExportReport
from addon.export.textures import TextureTable
from helpers import run_child

MiB = 1 << 20


def noisy_file(fmt, w=64, h=48, seed=3):
    """The bytes of a w x h RGBA image file with random texels (PIL writes BMP/TGA uncompressed)."""
    a = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(a, "RGBA").save(buf, format={"png": "PNG", "bmp": "BMP", "tga": "TGA"}[fmt])
    return buf.getvalue()


def png_chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def png(w, h, idat, depth=8, colour=6):
    """A PNG with a w x h header (8-bit RGBA unless told) and the given compressed image data."""
    ihdr = struct.pack(">IIBBBBB", w, h, depth, colour, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", ihdr) + png_chunk(b"IDAT", idat) + png_chunk(b"IEND", b"")


def flat_png(side):
    """A valid side x side grey PNG, compressed in pieces (never the raw image in memory)."""
    z = zlib.compressobj(9)
    row = b"\0" + b"\x80" * (4 * side)
    parts = [z.compress(row * 64) for _ in range(side // 64)]
    return png(side, side, b"".join(parts) + z.flush())


def damaged(data, how):
    if how == "truncated":
        return data[: len(data) * 3 // 5]
    out = bytearray(data)  # garbage over the middle of the image data
    mid = len(out) // 2
    out[mid:mid + 200] = np.random.default_rng(1).integers(0, 256, 200, dtype=np.uint8).tobytes()
    return bytes(out)


def blender_image(tmp_path, name, data, ext, packed):
    path = tmp_path / f"{name}.{ext}"
    path.write_bytes(data)
    img = bpy.data.images.load(str(path), check_existing=False)
    img.name = name
    if packed:
        img.pack()
        os.remove(path)  # only the .blend's copy remains
    return img


def load(images, **limits):
    """Export images as a material would; returns (scene, ids, warnings, natively decoded)."""
    report = ExportReport()
    scn = vxpg_core.Scene()
    table = TextureTable(scn, report, **limits)
    ids = [table.index(img, "Mat") for img in images]
    table.finish()
    return scn, ids, list(report.warnings), table.native_decoded


def texels(scn, tid):
    """An image's texels as stored: 8-bit RGBA, or None for the 1x1 float magenta fallback."""
    try:
        return scn.image_texels(tid)
    except ValueError:
        return None


@pytest.mark.parametrize("packed", [True, False], ids=["packed", "external"])
@pytest.mark.parametrize("how", ["truncated", "garbage"])
@pytest.mark.parametrize("fmt", ["png", "bmp", "tga"])
def test_corrupt_files_warn_fall_back_and_repeat(empty_scene, tmp_path, fmt, how, packed):
    data = damaged(noisy_file(fmt), how)
    runs = []
    for attempt in range(2):
        img = blender_image(tmp_path, f"bad_{fmt}_{attempt}", data, fmt, packed)
        scn, (tid,), warnings, native = load([img])
        runs.append(texels(scn, tid))
        if how == "truncated" or fmt == "png":  # garbage inside BMP/TGA pixels is just other texels
            assert native == 0, "a damaged file was taken as it is"
            assert any(img.name in w for w in warnings), warnings
        bpy.data.images.remove(img)
    a, b = runs
    assert (a is None) == (b is None)
    if a is not None:
        np.testing.assert_array_equal(a, b)  # no uninitialised memory in the texels


def test_intact_files_still_decode_natively(empty_scene, tmp_path):
    imgs = [blender_image(tmp_path, f"ok_{f}", noisy_file(f), f, packed=f != "png") for f in ("png", "bmp", "tga")]
    scn, ids, warnings, native = load(imgs)
    assert native == 3 and not warnings, warnings
    expect = np.random.default_rng(3).integers(0, 256, (48, 64, 4), dtype=np.uint8)[::-1]  # rows bottom-up
    for tid in ids:
        np.testing.assert_array_equal(texels(scn, tid), expect)


def test_png_inflating_past_its_declared_size_is_not_decoded(empty_scene, tmp_path):
    """A 1x1 PNG whose image data inflates to 256 MiB (a 'zip bomb', 256 KiB on disk): stb_image
    would allocate all of it; now its allocations stop at about 1 MiB and Blender's loader (which
    reads only the rows it needs) gets the file."""
    bomb = png(1, 1, zlib.compress(b"\0" * (256 * MiB), 9))
    assert len(bomb) < 1 * MiB
    img = blender_image(tmp_path, "Bomb", bomb, "png", packed=True)
    scn, (tid,), warnings, native = load([img])
    assert native == 0
    assert vxpg_core._core._last_decode_peak_bytes() < 4 * MiB, vxpg_core._core._last_decode_peak_bytes()
    assert any("'Bomb'" in w and "more memory than its 1x1 size" in w for w in warnings), warnings


def test_texture_memory_limit_refuses_later_images_in_order(empty_scene, tmp_path):
    """8 packed 2048^2 images (16 MiB of texels each) under a 40 MiB limit: the first two are
    decoded, the other six render magenta with a warning naming the image and the limit."""
    data = flat_png(2048)
    imgs = [blender_image(tmp_path, f"Big{i}", data, "png", packed=True) for i in range(8)]
    scn, ids, warnings, native = load(imgs, limit_bytes=40 * MiB)
    assert native == 2
    assert [texels(scn, t) is not None for t in ids] == [True, True] + [False] * 6
    for i in range(2, 8):
        assert any(f"'Big{i}'" in w and "texture memory limit (40 MiB" in w for w in warnings), warnings
    assert not any("'Big0'" in w or "'Big1'" in w for w in warnings)
    assert scn.image_bytes <= 40 * MiB


def test_images_blender_loads_count_against_the_limit(empty_scene, tmp_path):
    """A 16-bit PNG goes through Blender (as float, 16 bytes a texel): over the limit, magenta."""
    a = (np.arange(256 * 256 * 3, dtype=np.uint32).reshape(256, 256, 3) * 97 % 65536).astype(">u2")
    raw = b"".join(b"\0" + row.tobytes() for row in a)
    img = blender_image(tmp_path, "Deep", png(256, 256, zlib.compress(raw), depth=16, colour=2), "png", packed=False)
    scn, (tid,), warnings, native = load([img], limit_bytes=1 * MiB)  # it needs 1 MiB of float texels
    assert native == 0 and texels(scn, tid) is None
    assert any("'Deep'" in w and "texture memory limit" in w for w in warnings), warnings
    scn, (tid,), warnings, native = load([img], limit_bytes=2 * MiB)
    assert not any("'Deep'" in w for w in warnings), warnings


def test_decodes_in_flight_stay_within_their_budget(empty_scene, tmp_path):
    """With a budget below one image the decodes run one at a time: stb's peak is one image's."""
    data = flat_png(1024)
    srcs = [data] * 4
    lut = [i / 255 for i in range(256)]

    def peak(budget):
        scn = vxpg_core.Scene()
        ids = [scn.add_image(np.zeros((1, 1, 4), np.uint8), lut) for _ in srcs]
        res = scn.load_images(ids, srcs, [lut] * 4, [False] * 4, [False] * 4, 2, max_in_flight_bytes=budget)
        assert res == [None] * 4
        return vxpg_core._core._last_decode_peak_bytes()

    one_image = 1024 * 1024 * 4
    serial = peak(1.0)
    assert serial < 2.2 * one_image, serial  # 4 images on 2 threads would peak near 2x that


def test_load_images_rejects_ids_out_of_range():
    scn = vxpg_core.Scene()
    with pytest.raises(ValueError, match="image id 3 out of range"):
        scn.load_images([3], [b"x"], [[0.0] * 256], [False], [False])


def test_huge_packed_images_are_refused_before_decoding(tmp_path):
    """8 packed 16384^2 PNGs (1 GiB of texels each, 1 MiB on disk) under a 0.5 GiB limit, rendered
    in a fresh process: the render completes, all eight are refused by name from their headers,
    and the process's peak memory grows by less than 300 MiB."""
    blob = tmp_path / "huge.png"
    blob.write_bytes(flat_png(16384))
    grew, refused, native = (int(x) for x in run_child(f"""
        import resource
        from helpers import msb
        from addon import final_render
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = 'VXPG'
        scene.render.resolution_x = scene.render.resolution_y = 16
        scene.vxpg.samples = 1
        scene.vxpg.max_texture_memory = 0.5
        for i in range(8):  # one box a material a texture
            img = bpy.data.images.load({str(blob)!r}, check_existing=False)
            img.name = f"Huge{{i}}"
            img.pack()
            mat = msb.material(f"Tex{{i}}", kind="principled")
            nt = mat.node_tree
            bsdf = next(n for n in nt.nodes if n.type == 'BSDF_PRINCIPLED')
            tex = nt.nodes.new("ShaderNodeTexImage")
            tex.image = img
            nt.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
            msb.box(f"Box{{i}}", (i - 4, -1, 0), (i - 3.5, 1, 2), mat)
        msb.camera((0, -6, 2.5), (0, 0, 1))
        msb.light("Lamp", 'AREA', (0, -1, 4), energy=300.0, size=1.0)
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        bpy.ops.render.render()
        grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        st = final_render.LAST_STATS[-1]
        refused = sum(("'Huge" in w and "texture memory limit" in w) for w in st["warnings"])
        print("RESULT", grew * 1024, refused, st["images_decoded_natively"])
    """))
    assert refused == 8 and native == 0, (refused, native)
    assert grew < 300 * MiB, f"peak RSS grew by {grew / MiB:.0f} MiB"


def test_render_under_an_address_space_limit(tmp_path):
    """A farm node's `ulimit -v` (RLIMIT_AS 1.5 GiB above what Blender already maps): the texture
    limit and the film guard follow what is left, so two packed 16384^2 PNGs (1 GiB of texels
    each) are refused by name and the render completes; a 8192^2 frame is refused up front with
    a clear error. No abort, no MemoryError out of a decoder."""
    blob = tmp_path / "huge.png"
    blob.write_bytes(flat_png(16384))
    small = tmp_path / "small.png"
    small.write_bytes(noisy_file("png"))
    spp, refused, native, film = run_child(f"""
        import resource
        from helpers import msb
        from addon import final_render
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = 'VXPG'
        scene.render.resolution_x = scene.render.resolution_y = 64
        scene.vxpg.samples = 2
        for i, path in enumerate([{str(blob)!r}, {str(blob)!r}, {str(small)!r}]):
            img = bpy.data.images.load(path, check_existing=False)
            img.name = f"Tex{{i}}"
            img.pack()
            mat = msb.material(f"M{{i}}", kind="principled")
            tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
            tex.image = img
            mat.node_tree.links.new(tex.outputs["Color"], mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
            msb.box(f"Box{{i}}", (i - 1.5, -0.5, 0), (i - 0.6, 0.5, 1), mat)
        msb.camera((0, -6, 2.5), (0, 0, 0.5))
        msb.light("Lamp", 'AREA', (0, -1, 4), energy=300.0, size=1.0)
        with open("/proc/self/statm") as f:
            vm = int(f.read().split()[0]) * resource.getpagesize()
        resource.setrlimit(resource.RLIMIT_AS, (vm + (3 << 29), resource.RLIM_INFINITY))
        bpy.ops.render.render()
        st = final_render.LAST_STATS[-1]
        refused = sorted(w.split("'")[1] for w in st["warnings"] if "texture memory limit" in w)
        scene.render.resolution_x = scene.render.resolution_y = 8192
        try:
            bpy.ops.render.render()
            film = "rendered"
        except RuntimeError as e:
            film = "refused" if "GiB of memory" in str(e) else f"other: {{e}}"
        print("RESULT", st["spp"], ",".join(refused), st["images_decoded_natively"], film)
    """)
    assert spp == "2" and refused == "Tex0,Tex1" and native == "1", (spp, refused, native)
    assert film == "refused", film
