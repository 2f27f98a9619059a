"""addon/viewport_draw.py against a recording stand-in of Blender's `gpu` module.

The real `gpu` module refuses to draw in background mode, so nothing here touches it: the shim is
loaded by file path (no add-on package import) and handed fake gpu / gpu_extras.presets modules.
"""
import importlib.util
import os
import sys
import types

import numpy as np
import pytest

_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "addon", "viewport_draw.py")
_spec = importlib.util.spec_from_file_location("vxpg_viewport_draw_under_test", _PATH)
vd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(vd)

HALF_MAX = 65504.0


class Recorder:
    """Shared, ordered log of every call the fakes see."""

    def __init__(self):
        self.log = []
        self.textures = []
        self.buffers = []
        self.draws = []

    def names(self):
        return [entry[0] for entry in self.log]


def make_fakes(rec):
    class Buffer:
        def __init__(self, fmt, length, data):
            self.format, self.length = fmt, length
            self.data = np.array(data, dtype=np.float32, copy=True)  # snapshot of what was handed over
            rec.buffers.append(self)
            rec.log.append(("Buffer", fmt, length))

    class GPUTexture:
        def __init__(self, size, format=None, data=None):
            self.size, self.format, self.data = tuple(size), format, data
            self.width, self.height = self.size
            rec.textures.append(self)
            rec.log.append(("GPUTexture", self.size, format))

    gpu = types.ModuleType("gpu")
    gpu.types = types.SimpleNamespace(Buffer=Buffer, GPUTexture=GPUTexture)
    gpu.state = types.SimpleNamespace(blend_set=lambda mode: rec.log.append(("blend_set", mode)))
    gpu.shader = types.SimpleNamespace(
        from_builtin=lambda name: rec.log.append(("from_builtin", name)) or ("shader", name))

    def draw_texture_2d(texture, position, width, height, is_scene_linear_with_rec709_srgb_target=False):
        rec.draws.append(dict(texture=texture, position=tuple(position), width=width, height=height,
                              srgb=is_scene_linear_with_rec709_srgb_target))
        rec.log.append(("draw_texture_2d", texture))

    presets = types.ModuleType("gpu_extras.presets")
    presets.draw_texture_2d = draw_texture_2d
    return gpu, presets


class FakeEngine:
    def __init__(self, rec):
        self.rec = rec

    def bind_display_space_shader(self, scene):
        self.rec.log.append(("bind_display_space_shader", scene))

    def unbind_display_space_shader(self):
        self.rec.log.append(("unbind_display_space_shader",))


class Frame:
    def __init__(self, width, height, version, pixels=None):
        self.width, self.height, self.version = width, height, version
        if pixels is None:
            pixels = np.full((height, width, 4), 0.25, dtype=np.float32)
        self.pixels = pixels


SCENE = object()


@pytest.fixture
def setup():
    rec = Recorder()
    gpu, presets = make_fakes(rec)
    return rec, vd.ViewportDraw(gpu_module=gpu, presets_module=presets), FakeEngine(rec)


def test_to_half_range_exact_values():
    src = np.array([[[1e6, -1e6, np.inf, -np.inf], [np.nan, 0.5, -2.0, HALF_MAX]]], dtype=np.float32)
    before = src.copy()
    out = vd.to_half_range(src)
    assert vd.HALF_MAX == HALF_MAX
    assert out.dtype == np.float32 and out.shape == (1, 2, 4) and out.flags.c_contiguous
    np.testing.assert_array_equal(out.reshape(-1),
                                  [HALF_MAX, -HALF_MAX, HALF_MAX, -HALF_MAX, 0.0, 0.5, -2.0, HALF_MAX])
    assert out is not src
    np.testing.assert_array_equal(src[~np.isnan(src)], before[~np.isnan(before)])  # input untouched
    # non-contiguous input -> contiguous output
    strided = np.zeros((4, 6, 4), dtype=np.float32)[:, ::2]
    assert vd.to_half_range(strided).flags.c_contiguous


def test_upload_format_size_buffer_and_values(setup):
    rec, draw, engine = setup
    w, h = 3, 2  # smaller than the region (reduced-resolution navigation render)
    pixels = np.zeros((h, w, 4), dtype=np.float32)
    pixels[0, 0] = [1e6, -1e6, np.inf, -np.inf]
    pixels[1, 2] = [np.nan, 0.125, 7.0, 1.0]
    draw.draw(engine, SCENE, (40, 30), Frame(w, h, 1, pixels))

    assert len(rec.textures) == 1 and len(rec.buffers) == 1
    tex, buf = rec.textures[0], rec.buffers[0]
    assert tex.format == 'RGBA16F'
    assert tex.size == (w, h)  # frame size, not region size
    assert tex.data is buf
    assert buf.format == 'FLOAT' and buf.length == w * h * 4 and buf.data.size == w * h * 4
    flat = buf.data.reshape(-1)
    np.testing.assert_array_equal(flat[0:4], [HALF_MAX, -HALF_MAX, HALF_MAX, -HALF_MAX])
    np.testing.assert_array_equal(flat[(1 * w + 2) * 4:(1 * w + 2) * 4 + 4], [0.0, 0.125, 7.0, 1.0])
    assert np.isfinite(flat).all() and np.abs(flat).max() <= HALF_MAX


def test_call_order_and_quad_covers_region(setup):
    rec, draw, engine = setup
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))
    names = rec.names()
    i_blend = names.index("blend_set")
    i_bind = names.index("bind_display_space_shader")
    i_draw = names.index("draw_texture_2d")
    i_unbind = names.index("unbind_display_space_shader")
    assert rec.log[i_blend] == ("blend_set", 'ALPHA_PREMULT')
    assert rec.log[i_bind] == ("bind_display_space_shader", SCENE)
    assert i_blend < i_draw and i_bind < i_draw < i_unbind
    assert names.index("GPUTexture") < i_draw
    assert rec.log[-1] == ("blend_set", 'NONE') and i_unbind < len(rec.log) - 1
    assert names.count("bind_display_space_shader") == 1 and names.count("unbind_display_space_shader") == 1
    assert len(rec.draws) == 1
    d = rec.draws[0]
    assert d["texture"] is rec.textures[0]
    assert d["position"] == (0, 0) and (d["width"], d["height"]) == (40, 30)
    assert d["srgb"] is False  # the viewport applies the display transform; no second conversion


def test_reupload_only_on_version_or_size_change(setup):
    rec, draw, engine = setup
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))
    draw.draw(engine, SCENE, (80, 60), Frame(3, 2, 1))  # region resize alone: same texture
    assert len(rec.textures) == 1 and len(rec.buffers) == 1
    assert [d["texture"] for d in rec.draws] == [rec.textures[0]] * 3
    assert (rec.draws[-1]["width"], rec.draws[-1]["height"]) == (80, 60)

    draw.draw(engine, SCENE, (80, 60), Frame(3, 2, 2, np.full((2, 3, 4), 2.0, np.float32)))
    assert len(rec.textures) == 2
    np.testing.assert_array_equal(rec.buffers[-1].data, np.full(24, 2.0, np.float32))
    assert rec.draws[-1]["texture"] is rec.textures[1]

    draw.draw(engine, SCENE, (80, 60), Frame(8, 6, 2))  # same version, new size
    assert len(rec.textures) == 3 and rec.textures[2].size == (8, 6)
    assert rec.buffers[-1].length == 8 * 6 * 4


def test_none_frame_draws_nothing(setup):
    rec, draw, engine = setup
    draw.draw(engine, SCENE, (40, 30), None)
    assert rec.log == []
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))
    draw.draw(engine, SCENE, (40, 30), None)
    assert len(rec.draws) == 1


def test_free_drops_texture(setup):
    rec, draw, engine = setup
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))
    draw.free()
    assert draw._texture is None
    draw.free()  # idempotent
    draw.draw(engine, SCENE, (40, 30), Frame(3, 2, 1))  # same version, but the texture was dropped
    assert len(rec.textures) == 2 and rec.draws[-1]["texture"] is rec.textures[1]


def test_lazy_import_uses_gpu_module_at_first_draw(monkeypatch):
    rec = Recorder()
    gpu, presets = make_fakes(rec)
    extras = types.ModuleType("gpu_extras")
    extras.presets = presets
    monkeypatch.setitem(sys.modules, "gpu", gpu)
    monkeypatch.setitem(sys.modules, "gpu_extras", extras)
    monkeypatch.setitem(sys.modules, "gpu_extras.presets", presets)
    draw = vd.ViewportDraw()
    assert rec.log == []
    draw.draw(FakeEngine(rec), SCENE, (10, 10), Frame(2, 2, 1))
    assert len(rec.textures) == 1 and len(rec.draws) == 1


def test_render_region_draws_at_its_place(setup):
    rec, draw, engine = setup
    draw.draw(engine, SCENE, (40, 30), Frame(8, 6, 1), window=(10, 12, 8, 6))
    d = rec.draws[-1]
    assert d["position"] == (10, 12) and (d["width"], d["height"]) == (8, 6)
