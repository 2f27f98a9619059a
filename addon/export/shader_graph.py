"""Blender texture / utility nodes -> the native ShaderGraph (native/cpp/shader_graph.h).

A value is a Python constant (float or RGB tuple) or a Ref to a graph node; constants stay
constants, so untextured materials produce no graph at all. Socket conversions follow Blender:
float -> colour/vector broadcast (free natively), colour -> float = luminance, vector -> float =
average. A node's mode is packed from named fields by the core's own table
(vxpg_core._core.graph_modes(), native/cpp/graph_modes.h): no enumeration or bit position is
written down here.
"""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any, Protocol

from ..native import core

if TYPE_CHECKING:
    from collections.abc import Callable, Container, Iterable, Mapping, Sequence

    import bpy

    from . import ExportReport
    from .textures import TextureTable

RAMP_SIZE = 1024

# Procedural textures not evaluated natively yet: replaced by their mean value (with a warning).
APPROXIMATED_TEXTURES = {"ShaderNodeTexMagic", "ShaderNodeTexMusgrave", "ShaderNodeTexBrick",
                         "ShaderNodeTexGabor", "ShaderNodeTexPointDensity", "ShaderNodeTexIES", "ShaderNodeTexSky"}
DIMENSIONS = {"1D": 1, "2D": 2, "3D": 3, "4D": 4}


@functools.cache
def _mode_table() -> dict:
    return core().graph_modes()


def mode_values(enum: str) -> list[str]:
    """The value names of one of the core's mode enumerations (e.g. 'MATH_OPS'), in value order."""
    return _mode_table()["enums"][enum]


def pack_mode(op: str, **fields: object) -> int:
    """An op's mode from its fields by the core's layout: enumerations by value name, flags as
    bools, integers as ints. Every field of the op must be given (ops without fields take none);
    ValueError names what is unknown, missing or out of range."""
    layout = _mode_table()["ops"][op]
    names = [f["name"] for f in layout]
    if set(fields) != set(names):
        missing, extra = sorted(set(names) - set(fields)), sorted(set(fields) - set(names))
        raise ValueError(f"{op} mode: missing fields {missing}, extra fields {extra}")
    mode = 0
    for f in layout:
        v = fields[f["name"]]
        if f["values"] is not None:
            values = mode_values(f["values"])
            if v not in values:
                raise ValueError(f"{op} mode: {f['name']} {v!r} is not one of {f['values']}")
            v = values.index(v)
        v = int(v)
        if not 0 <= v < 1 << f["bits"]:
            raise ValueError(f"{op} mode: {f['name']} {v} does not fit {f['bits']} bits")
        mode |= v << f["shift"]
    return mode


def _legacy_voronoi_hash() -> bool:
    """Blender 4's Cycles hashed Voronoi cells by their float corner; Blender 5 uses an integer hash."""
    try:
        import bpy
        return bpy.app.version < (5, 0, 0)
    except ImportError:
        return False


def image_alpha_flags(node: bpy.types.ShaderNodeTexImage, img: bpy.types.Image) -> list[float]:
    """The IMAGE op's alpha flags, Cycles' rules for 8-bit images (measured against Cycles):
    straight texels are associated (colour x alpha) before interpolation; Premultiplied ones are
    not (they are stored as Cycles of this Blender version reads them, textures.PREMUL_BYTES_AS_FILE);
    the result is divided by alpha only when the node's Alpha output is linked, so an
    unlinked Alpha leaves a straight image's Color premultiplied. Non-Color, Channel Packed and
    None images keep their values. Float images (flag 2) divide premultiplied data."""
    cs = img.colorspace_settings
    raw = getattr(cs, "is_data", False) or cs.name == "Non-Color" or img.alpha_mode in ('CHANNEL_PACKED', 'NONE')
    premul = img.alpha_mode == 'PREMUL'
    unassociate = node.outputs["Alpha"].is_linked and not raw
    return [float(unassociate), float(not raw and not premul), float(premul)]


class Unsupported(Exception):
    pass


class Ref:
    """A graph node output; kind is 'float', 'color' or 'vector'."""
    __slots__ = ("i", "kind")

    def __init__(self, i: int, kind: str) -> None:
        self.i, self.kind = i, kind


# A value in the graph: a constant (float or RGB / vector tuple) or a graph node output.
Value = float | tuple[float, ...] | Ref


class TextureContext(Protocol):
    """What the graph needs from its scene: the image table and UV-layer ids (MaterialTable)."""
    @property
    def images(self) -> TextureTable | None: ...

    def uv_layer_id(self, name: str) -> int: ...


def is_const(v: Value) -> bool:
    return not isinstance(v, Ref)


def _broadcast(v: float | Sequence[float]) -> tuple[float, ...]:
    return (v, v, v) if isinstance(v, float) else tuple(v)


class GraphBuilder:
    def __init__(self, mat_name: str, textures: TextureContext, report: ExportReport | None) -> None:
        self.mat_name = mat_name
        self.textures = textures
        self.report = report
        self.nodes: list[dict[str, object]] = []
        self.luts: list[list[float]] = []
        self._cache: dict[tuple, Any] = {}  # node index (int) or output Value of what is in the graph already
        self._depth = 0  # nesting of output() calls (MAX_DEPTH)
        self.uv_names: set[str] = set()  # UV layers read ("" = active render layer)
        self.tangent_names: set[str] = set()  # UV layers whose tangents normal maps read
        self.notes: list[str] = []  # approximations, reported once per material

    # -- graph primitives ----------------------------------------------------------------------
    def node(self, op: str, ins: Iterable[Value | None] = (), mode: Mapping[str, object] | None = None,
             p: Iterable[float] = (), tex: int = -1, kind: str = 'color') -> Ref:
        """Append a node; `mode` holds its mode's fields by name (pack_mode)."""
        ins = [self.ref(x) for x in ins]
        try:
            m = pack_mode(op, **(mode or {}))
        except ValueError as e:  # an option the core has no value for: the material falls back, named
            raise Unsupported(str(e)) from e
        self.nodes.append({"op": op, "mode": m, "in": ins, "p": [float(x) for x in p], "tex": int(tex)})
        return Ref(len(self.nodes) - 1, kind)

    def ref(self, v: Value | Sequence[float] | None) -> int:
        """Node index of a value (constants become Const nodes); None -> -1 (unconnected)."""
        if v is None:
            return -1
        if isinstance(v, Ref):
            return v.i
        c = _broadcast(float(v) if not isinstance(v, (tuple, list)) else v)
        key = ("const",) + tuple(c)
        if key not in self._cache:
            self.nodes.append({"op": "CONST", "mode": 0, "in": [], "p": [*c[:3], 1.0], "tex": -1})
            self._cache[key] = len(self.nodes) - 1
        return self._cache[key]

    def to_float(self, v: Value | Sequence[float]) -> float | Ref:
        if is_const(v):
            if isinstance(v, (tuple, list)):
                return 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]
            return float(v)
        if v.kind == 'float':
            return v
        return self.node("GRAY" if v.kind == 'color' else "AVERAGE", [v], kind='float')

    def to_vec(self, v: Value | Sequence[float]) -> tuple[float, ...] | Ref:
        if is_const(v):
            return _broadcast(float(v)) if not isinstance(v, (tuple, list)) else tuple(float(x) for x in v[:3])
        return v

    def mul(self, a: Value, b: Value) -> Value:
        """Float x float, or colour x float (floats broadcast natively)."""
        if is_const(a) and is_const(b):
            if isinstance(a, tuple) or isinstance(b, tuple):
                return tuple(x * y for x, y in zip(_broadcast(a), _broadcast(b)))
            return a * b
        if is_const(a) and not isinstance(a, tuple) and a == 1.0:
            return b
        if is_const(b) and not isinstance(b, tuple) and b == 1.0:
            return a
        color = (isinstance(a, tuple) or (isinstance(a, Ref) and a.kind != 'float') or
                 isinstance(b, tuple) or (isinstance(b, Ref) and b.kind != 'float'))
        if color:
            return self.node("VECMATH", [a, b], mode={"operation": "MULTIPLY"}, kind='color')
        return self.node("MATH", [a, b], mode={"operation": "MULTIPLY"}, kind='float')

    def add(self, a: Value, b: Value) -> Value:
        if is_const(a) and is_const(b):
            if isinstance(a, tuple) or isinstance(b, tuple):
                return tuple(x + y for x, y in zip(_broadcast(a), _broadcast(b)))
            return a + b
        if is_const(a) and not any(_broadcast(a)):
            return b
        if is_const(b) and not any(_broadcast(b)):
            return a
        return self.node("VECMATH", [a, b], mode={"operation": "ADD"}, kind='color')

    def one_minus(self, f: float | Ref) -> float | Ref:
        if is_const(f):
            return 1.0 - f
        return self.node("MATH", [1.0, f], mode={"operation": "SUBTRACT"}, kind='float')

    def clamp01(self, f: float | Ref) -> float | Ref:
        if is_const(f):
            return min(1.0, max(0.0, f))
        return self.node("CLAMP", [f, 0.0, 1.0], mode={"clamp_type": "MINMAX"}, kind='float')

    def graph(self) -> dict[str, list] | None:
        return {"nodes": self.nodes, "luts": self.luts} if self.nodes else None

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    # -- sockets -------------------------------------------------------------------------------
    @staticmethod
    def linked_from(socket: bpy.types.NodeSocket
                    ) -> tuple[bpy.types.Node, bpy.types.NodeSocket] | tuple[None, None]:
        for link in socket.links:
            if link.is_valid and not link.is_muted:
                return link.from_node, link.from_socket
        return None, None

    def socket(self, node: bpy.types.Node, *names: str) -> bpy.types.NodeSocket:
        for n in names:
            for s in node.inputs:
                if (s.name == n or s.identifier == n) and s.enabled:
                    return s
        for n in names:
            s = node.inputs.get(n)
            if s is not None:
                return s
        raise Unsupported(f"node '{node.name}' has no input {names[0]!r}")

    def value(self, node: bpy.types.Node, *names: str, kind: str = 'float') -> Value:
        return self.socket_value(self.socket(node, *names), kind)

    def socket_value(self, sock: bpy.types.NodeSocket, kind: str = 'float',
                     default_vector: Callable[[], Value] | None = None) -> Value:
        """The value arriving at an input socket, converted to kind."""
        src, out = self.linked_from(sock)
        if src is None:
            if default_vector is not None:
                return default_vector()
            if not hasattr(sock, "default_value"):
                return 0.0 if kind == 'float' else (0.0, 0.0, 0.0)
            v = sock.default_value
            try:
                seq = tuple(float(x) for x in v)
                v = seq[:3]
            except TypeError:
                v = float(v)
        else:
            v = self.output(src, out)
        if kind == 'float':
            return self.to_float(v)
        return self.to_vec(v)

    def vector_input(self, node: bpy.types.Node, name: str, default: Callable[[], Value]) -> Value:
        """A texture's Vector input; unconnected -> the node's default coordinates."""
        sock = self.socket(node, name)
        return self.socket_value(sock, 'vector', default_vector=default)

    # -- coordinates ---------------------------------------------------------------------------
    def uv(self, name: str = "") -> Ref:
        self.uv_names.add(name or "")
        key = ("uv", name or "")
        if key not in self._cache:
            self._cache[key] = self.node("UV", mode={"layer": self.textures.uv_layer_id(name or "")}, kind='vector').i
        return Ref(self._cache[key], 'vector')

    def generated(self) -> Ref:
        return self.node("GENERATED", kind='vector')

    # -- node outputs --------------------------------------------------------------------------
    # Links followed from a closure input before giving up: the walk is recursive (about five
    # Python frames per node) and must stay well inside Python's recursion limit (1000) on every
    # Blender's Python; a cycle or a chain this long is not a material we can render.
    MAX_DEPTH = 128

    def output(self, node: bpy.types.Node, out: bpy.types.NodeSocket) -> Value:
        key = ("out", node.name, out.identifier)
        if key in self._cache:
            r = self._cache[key]
            return r
        self._depth += 1
        try:
            if self._depth > self.MAX_DEPTH:
                raise Unsupported(f"its node graph is nested more than {self.MAX_DEPTH} nodes deep")
            v = self._output(node, out)
        finally:
            self._depth -= 1
        self._cache[key] = v
        return v

    def _output(self, node: bpy.types.Node, out: bpy.types.NodeSocket) -> Value:
        t = node.bl_idname
        oname = out.name
        f = self.value
        if t in ('ShaderNodeRGB', 'ShaderNodeValue'):
            v = out.default_value
            try:
                return tuple(float(x) for x in v)[:3]
            except TypeError:
                return float(v)
        if t == 'NodeReroute':
            src, so = self.linked_from(node.inputs[0])
            if src is None:
                return 0.0
            return self.output(src, so)
        if t == 'ShaderNodeTexImage':
            return self._image(node, oname)
        if t == 'ShaderNodeTexCoord':
            if oname == 'UV':
                return self.uv("")
            if oname == 'Generated':
                return self.generated()
            if oname == 'Object':
                if node.object is not None:
                    raise Unsupported(f"Texture Coordinate '{node.name}': Object coordinates of another object")
                return self.node("OBJECT", kind='vector')
            if oname == 'Normal':
                return self.node("OBJ_NORMAL", kind='vector')
            raise Unsupported(f"Texture Coordinate output '{oname}' is not supported")
        if t == 'ShaderNodeUVMap':
            return self.uv(node.uv_map)
        if t == 'ShaderNodeNewGeometry':
            ops = {'Position': "POSITION", 'Normal': "NORMAL", 'True Normal': "TRUE_NORMAL", 'Incoming': "INCOMING",
                   'Backfacing': "BACKFACING"}
            if oname not in ops:
                raise Unsupported(f"Geometry output '{oname}' is not supported")
            return self.node(ops[oname], kind='float' if oname == 'Backfacing' else 'vector')
        if t == 'ShaderNodeMapping':
            vec = self.socket_value(self.socket(node, 'Vector'), 'vector')
            p = []
            for name in ('Location', 'Rotation', 'Scale'):
                s = node.inputs.get(name)
                if s is None or not s.enabled:
                    p += [0.0, 0.0, 0.0] if name != 'Scale' else [1.0, 1.0, 1.0]
                    continue
                if s.is_linked:
                    raise Unsupported(f"Mapping '{node.name}': a linked {name} is not supported")
                p += [float(x) for x in s.default_value]
            return self.node("MAPPING", [vec], mode={"vector_type": node.vector_type}, p=p, kind='vector')
        if t == 'ShaderNodeMath':
            ins = [self.socket_value(s, 'float') for s in node.inputs[:3]]
            return self.node("MATH", ins, mode={"operation": node.operation}, p=[1.0 if node.use_clamp else 0.0],
                             kind='float')
        if t == 'ShaderNodeVectorMath':
            vs = [s for s in node.inputs if s.type == 'VECTOR']
            ins = [self.socket_value(s, 'vector') for s in vs[:3]]
            while len(ins) < 3:
                ins.append(None)
            sc = node.inputs.get('Scale')
            scale = self.socket_value(sc, 'float') if sc is not None else 1.0
            if node.operation == 'REFRACT':
                scale = self.socket_value(node.inputs['IOR'], 'float') if 'IOR' in node.inputs else scale
            float_op = node.operation in ('DOT_PRODUCT', 'DISTANCE', 'LENGTH')
            return self.node("VECMATH", ins + [scale], mode={"operation": node.operation},
                             kind='float' if float_op else 'vector')
        if t == 'ShaderNodeMix':
            dt = node.data_type
            if dt not in ('FLOAT', 'VECTOR', 'RGBA'):
                raise Unsupported(f"Mix '{node.name}': data type {dt} is not supported")
            suffix = {'FLOAT': 'Float', 'VECTOR': 'Vector', 'RGBA': 'Color'}[dt]
            kind = {'FLOAT': 'float', 'VECTOR': 'vector', 'RGBA': 'color'}[dt]
            if dt == 'VECTOR' and node.factor_mode == 'NON_UNIFORM':
                fac = self.socket_value(self.socket(node, 'Factor_Vector'), 'vector')
            else:
                fac = self.socket_value(self.socket(node, 'Factor_Float'), 'float')
            a = self.socket_value(self.socket(node, 'A_' + suffix), 'float' if dt == 'FLOAT' else 'vector')
            b = self.socket_value(self.socket(node, 'B_' + suffix), 'float' if dt == 'FLOAT' else 'vector')
            blend = node.blend_type if dt == 'RGBA' else 'MIX'
            clamp_res = dt == 'RGBA' and node.clamp_result
            return self.node("MIX", [fac, a, b], mode={"blend_type": blend},
                             p=[1.0 if clamp_res else 0.0, 1.0 if node.clamp_factor else 0.0], kind=kind)
        if t == 'ShaderNodeMixRGB':
            fac = f(node, 'Fac')
            a = self.value(node, 'Color1', kind='color')
            b = self.value(node, 'Color2', kind='color')
            return self.node("MIX", [fac, a, b], mode={"blend_type": node.blend_type},
                             p=[1.0 if node.use_clamp else 0.0, 1.0], kind='color')
        if t == 'ShaderNodeInvert':
            return self.node("INVERT", [f(node, 'Fac'), self.value(node, 'Color', kind='color')], kind='color')
        if t == 'ShaderNodeHueSaturation':
            return self.node("HSV", [f(node, 'Hue'), f(node, 'Saturation'), f(node, 'Value'), f(node, 'Fac'),
                                     self.value(node, 'Color', kind='color')], kind='color')
        if t == 'ShaderNodeGamma':
            return self.node("GAMMA", [self.value(node, 'Color', kind='color'), f(node, 'Gamma')], kind='color')
        if t == 'ShaderNodeBrightContrast':
            return self.node("BRIGHT_CONTRAST", [self.value(node, 'Color', kind='color'), f(node, 'Bright'),
                                                 f(node, 'Contrast')], kind='color')
        if t == 'ShaderNodeValToRGB':
            key = ("ramp", node.name)
            if key not in self._cache:
                ramp = node.color_ramp
                lut = []
                for i in range(RAMP_SIZE):
                    lut += [float(x) for x in ramp.evaluate(i / (RAMP_SIZE - 1))]
                self.luts.append(lut)
                self._cache[key] = self.node("LUT", [f(node, 'Fac')], mode={"kind": "COLOR_RAMP"}, tex=len(self.luts) - 1).i
            r = Ref(self._cache[key], 'color')
            if oname == 'Alpha':
                return self.node("ALPHA", [r], kind='float')
            return r
        if t in ('ShaderNodeRGBCurve', 'ShaderNodeVectorCurve', 'ShaderNodeFloatCurve'):
            return self._curves(node, t, oname)
        if t in ('ShaderNodeSeparateColor', 'ShaderNodeSeparateRGB', 'ShaderNodeSeparateHSV', 'ShaderNodeSeparateXYZ'):
            src = self.value(node, 'Color', 'Image', 'Vector', kind='vector')
            mode = getattr(node, "mode", 'HSV' if t == 'ShaderNodeSeparateHSV' else 'RGB')
            if mode == 'HSV':
                src = self.node("COLOR_CONVERT", [src], mode={"conversion": "RGB_TO_HSV"})
            elif mode == 'HSL':
                src = self.node("COLOR_CONVERT", [src], mode={"conversion": "RGB_TO_HSL"})
            idx = {'Red': 0, 'R': 0, 'X': 0, 'Hue': 0, 'H': 0, 'Green': 1, 'G': 1, 'Y': 1, 'Saturation': 1, 'S': 1,
                   'Blue': 2, 'B': 2, 'Z': 2, 'Value': 2, 'V': 2, 'Lightness': 2, 'L': 2}[oname]
            return self.node("CHANNEL", [src], mode={"channel": idx}, kind='float')
        if t in ('ShaderNodeCombineColor', 'ShaderNodeCombineRGB', 'ShaderNodeCombineHSV', 'ShaderNodeCombineXYZ'):
            ins = [self.socket_value(s, 'float') for s in node.inputs if s.enabled][:3]
            v = self.node("COMBINE", ins, kind='vector' if t == 'ShaderNodeCombineXYZ' else 'color')
            mode = getattr(node, "mode", 'HSV' if t == 'ShaderNodeCombineHSV' else 'RGB')
            if mode == 'HSV':
                v = self.node("COLOR_CONVERT", [v], mode={"conversion": "HSV_TO_RGB"})
            elif mode == 'HSL':
                v = self.node("COLOR_CONVERT", [v], mode={"conversion": "HSL_TO_RGB"})
            return v
        if t == 'ShaderNodeFresnel':
            n = self._normal_input(node)
            return self.node("FRESNEL", [f(node, 'IOR'), n], kind='float')
        if t == 'ShaderNodeLayerWeight':
            n = self._normal_input(node)
            return self.node("LAYER_WEIGHT", [f(node, 'Blend'), n], mode={"output": "FRESNEL" if oname == 'Fresnel' else "FACING"}, kind='float')
        if t == 'ShaderNodeTexChecker':
            vec = self.vector_input(node, 'Vector', self.generated)
            r = self.node("CHECKER", [vec, self.value(node, 'Color1', kind='color'),
                                      self.value(node, 'Color2', kind='color'), f(node, 'Scale')])
            return self.node("ALPHA", [r], kind='float') if oname == 'Fac' else r
        if t == 'ShaderNodeTexGradient':
            vec = self.vector_input(node, 'Vector', self.generated)
            return self.node("GRADIENT", [vec], mode={"gradient_type": node.gradient_type},
                             kind='float' if oname == 'Fac' else 'color')
        if t == 'ShaderNodeNormalMap':
            # Blender's BLENDER_OBJECT / BLENDER_WORLD spaces are the same maps in its Z-up convention.
            space = {'BLENDER_OBJECT': 'OBJECT', 'BLENDER_WORLD': 'WORLD'}.get(node.space, node.space)
            p = [0.0]
            if space == 'TANGENT':
                self.tangent_names.add(node.uv_map or "")
                self.uv_names.add(node.uv_map or "")
                p = [float(self.textures.uv_layer_id(node.uv_map or ""))]
            return self.node("NORMAL_MAP", [f(node, 'Strength'), self.value(node, 'Color', kind='color')],
                             mode={"space": space}, p=p, kind='vector')
        if t == 'ShaderNodeTangent':
            if node.direction_type == 'UV_MAP':
                self.tangent_names.add(node.uv_map or "")
                self.uv_names.add(node.uv_map or "")
                return self.node("TANGENT", mode={"direction_type": "UV_MAP"}, p=[float(self.textures.uv_layer_id(node.uv_map or ""))],
                                 kind='vector')
            return self.node("TANGENT", mode={"direction_type": "RADIAL"}, p=[float("XYZ".index(node.axis))], kind='vector')
        if t == 'ShaderNodeBump':
            n = self.socket(node, 'Normal')
            normal = self.socket_value(n, 'vector') if n.is_linked else None
            height = self.socket(node, 'Height')
            if not height.is_linked:
                return normal if normal is not None else self.node("NORMAL", kind='vector')
            h = self.socket_value(height, 'float')
            if is_const(h):
                return normal if normal is not None else self.node("NORMAL", kind='vector')
            return self.node("BUMP", [h, f(node, 'Strength'), f(node, 'Distance'), normal],
                             mode={"invert": node.invert}, kind='vector')
        if t == 'ShaderNodeClamp':
            return self.node("CLAMP", [f(node, 'Value'), f(node, 'Min'), f(node, 'Max')],
                             mode={"clamp_type": node.clamp_type}, kind='float')
        if t == 'ShaderNodeMapRange':
            if node.data_type != 'FLOAT':
                raise Unsupported(f"Map Range '{node.name}': vector mode is not supported")
            ins = [f(node, n) for n in ('Value', 'From Min', 'From Max', 'To Min', 'To Max')]
            steps = node.inputs.get('Steps')
            st = float(steps.default_value) if steps is not None else 4.0
            return self.node("MAP_RANGE", ins, mode={"interpolation_type": node.interpolation_type},
                             p=[1.0 if node.clamp else 0.0, st], kind='float')
        if t == 'ShaderNodeTexNoise':
            return self._noise(node, oname)
        if t == 'ShaderNodeTexWhiteNoise':
            return self._white_noise(node, oname)
        if t == 'ShaderNodeTexVoronoi':
            return self._voronoi(node, oname)
        if t == 'ShaderNodeTexWave':
            return self._wave(node, oname)
        if t in APPROXIMATED_TEXTURES:
            self.note(f"{node.bl_label} texture '{node.name}' ({t}) is not evaluated yet; using its mean value 0.5")
            return 0.5 if out.type == 'VALUE' else (0.5, 0.5, 0.5)
        raise Unsupported(f"input node '{node.name}' ({t}) is not supported")

    # -- procedural textures (native/cpp/procedural.h) ------------------------------------------
    def pack3(self, a: Value, b: Value = 0.0, c: Value = 0.0) -> Value:
        """Three floats in one value (x, y, z): a constant stays a constant."""
        if is_const(a) and is_const(b) and is_const(c):
            return (float(a), float(b), float(c))
        return self.node("COMBINE", [a, b, c], kind='vector')

    def _opt(self, node: bpy.types.Node, name: str, *names: str) -> Value:
        s = None
        for n in (name,) + names:
            s = node.inputs.get(n)
            if s is not None:
                break
        if s is None:
            return 0.0
        return self.socket_value(s, 'float')

    def _check_mapping(self, node: bpy.types.Node) -> None:
        tm = getattr(node, "texture_mapping", None)
        if tm is None:
            return
        ident = (tuple(tm.translation) == (0.0, 0.0, 0.0) and tuple(tm.rotation) == (0.0, 0.0, 0.0) and
                 tuple(tm.scale) == (1.0, 1.0, 1.0) and not tm.use_min and not tm.use_max and
                 (tm.mapping_x, tm.mapping_y, tm.mapping_z) == ('X', 'Y', 'Z'))
        if not ident:
            self.note(f"{node.bl_label} texture '{node.name}': its texture mapping (node properties) is ignored")

    def _tex_vector(self, node: bpy.types.Node, dims: int, default: Callable[[], Value]) -> Value:
        """A procedural texture's Vector input (unused in 1D, where Blender 5 hides the socket)."""
        if dims == 1:
            return (0.0, 0.0, 0.0)
        return self.vector_input(node, 'Vector', default)

    def _proc_outputs(self, node: bpy.types.Node, r: Ref, oname: str, alpha_names: Container[str]) -> Ref:
        """Procedural nodes hold a colour/vector in RGB and a float output in alpha."""
        if oname in alpha_names:
            return self.node("ALPHA", [r], kind='float')
        return r

    def _noise(self, node: bpy.types.Node, oname: str) -> Ref:
        key = ("noise", node.name)
        if key not in self._cache:
            self._check_mapping(node)
            dims = DIMENSIONS.get(getattr(node, "noise_dimensions", "3D"), 3)
            ntype = getattr(node, "noise_type", "FBM")
            if ntype not in mode_values("NOISE_TYPES"):
                self.note(f"Noise texture '{node.name}': type {ntype} is rendered as fBM")
                ntype = "FBM"
            normalize = bool(getattr(node, "normalize", True))
            color = node.outputs["Color"].is_linked
            vec = self._tex_vector(node, dims, self.generated)
            f = self._opt
            ins = [vec, self.pack3(f(node, 'W'), f(node, 'Scale'), f(node, 'Detail')),
                   self.pack3(f(node, 'Roughness'), f(node, 'Lacunarity'), f(node, 'Distortion')),
                   self.pack3(f(node, 'Offset'), f(node, 'Gain'))]
            mode = {"dimensions": dims, "noise_type": ntype, "normalize": normalize, "color": color}
            self._cache[key] = self.node("NOISE_TEX", ins, mode=mode, kind='color').i
        return self._proc_outputs(node, Ref(self._cache[key], 'color'), oname, ('Fac',))

    def _white_noise(self, node: bpy.types.Node, oname: str) -> Ref:
        key = ("white_noise", node.name)
        if key not in self._cache:
            dims = DIMENSIONS.get(getattr(node, "noise_dimensions", "3D"), 3)
            color = node.outputs["Color"].is_linked
            vec = self._tex_vector(node, dims, lambda: (0.0, 0.0, 0.0))
            mode = {"dimensions": dims, "color": color}
            self._cache[key] = self.node("WHITE_NOISE", [vec, self._opt(node, 'W')], mode=mode, kind='color').i
        return self._proc_outputs(node, Ref(self._cache[key], 'color'), oname, ('Value',))

    def _voronoi(self, node: bpy.types.Node, oname: str) -> Ref:
        pos = oname in ('Position', 'W')
        key = ("voronoi", node.name, pos)
        if key not in self._cache:
            self._check_mapping(node)
            dims = DIMENSIONS.get(getattr(node, "voronoi_dimensions", "3D"), 3)
            feature = getattr(node, "feature", "F1")
            metric = getattr(node, "distance", "EUCLIDEAN")
            if feature not in mode_values("VORONOI_FEATURES"):
                self.note(f"Voronoi texture '{node.name}': feature {feature} is rendered as F1")
                feature = "F1"
            if metric not in mode_values("VORONOI_METRICS"):
                self.note(f"Voronoi texture '{node.name}': metric {metric} is rendered Euclidean")
                metric = "EUCLIDEAN"
            normalize = bool(getattr(node, "normalize", False))
            vec = self._tex_vector(node, dims, self.generated)
            f = self._opt
            ins = [vec, self.pack3(f(node, 'W'), f(node, 'Scale'), f(node, 'Detail')),
                   self.pack3(f(node, 'Roughness'), f(node, 'Lacunarity'), f(node, 'Smoothness')),
                   self.pack3(f(node, 'Exponent'), f(node, 'Randomness'))]
            mode = {"dimensions": dims, "feature": feature, "distance": metric, "normalize": normalize,
                    "position": pos, "legacy_hash": _legacy_voronoi_hash()}
            self._cache[key] = self.node("VORONOI", ins, mode=mode, kind='vector' if pos else 'color').i
        return self._proc_outputs(node, Ref(self._cache[key], 'vector' if pos else 'color'), oname,
                                  ('Distance', 'W', 'Radius'))

    def _wave(self, node: bpy.types.Node, oname: str) -> Ref:
        key = ("wave", node.name)
        if key not in self._cache:
            self._check_mapping(node)
            mode = {"wave_type": node.wave_type, "bands_direction": node.bands_direction,
                    "rings_direction": node.rings_direction, "wave_profile": node.wave_profile}
            vec = self.vector_input(node, 'Vector', self.generated)
            f = self._opt
            ins = [vec, self.pack3(f(node, 'Scale'), f(node, 'Distortion'), f(node, 'Detail')),
                   self.pack3(f(node, 'Detail Scale'), f(node, 'Detail Roughness'), f(node, 'Phase Offset'))]
            self._cache[key] = self.node("WAVE", ins, mode=mode, kind='color').i
        r = Ref(self._cache[key], 'color')
        return Ref(r.i, 'float') if oname == 'Fac' else r

    def _normal_input(self, node: bpy.types.Node) -> Value | None:
        s = node.inputs.get('Normal')
        if s is not None and s.is_linked:
            return self.socket_value(s, 'vector')
        return None

    def _image(self, node: bpy.types.ShaderNodeTexImage, oname: str) -> Value:
        key = ("image", node.name)
        if key not in self._cache:
            img = node.image
            if img is None:  # Cycles renders an image-less texture node black... with magenta in the viewport
                self._cache[key] = self.ref((0.0, 0.0, 0.0))
            else:
                if node.projection != 'FLAT':
                    self.note(f"Image Texture '{node.name}': {node.projection.lower()} projection is rendered flat")
                # Smart is Cubic, as in Cycles' CPU kernel (no mip-maps to choose between).
                interp = {'Smart': 'Cubic'}.get(node.interpolation, node.interpolation)
                if interp not in mode_values("IMAGE_INTERPOLATIONS"):
                    self.note(f"Image Texture '{node.name}': {interp} interpolation is rendered Linear")
                    interp = 'Linear'
                extension = node.extension
                if extension not in mode_values("IMAGE_EXTENSIONS"):
                    self.note(f"Image Texture '{node.name}': extension {extension} is rendered as Repeat")
                    extension = 'REPEAT'
                if img.source in ('SEQUENCE', 'MOVIE', 'TILED'):
                    self.note(f"Image Texture '{node.name}': {img.source.lower()} images use their first frame/tile")
                vec = self.vector_input(node, 'Vector', lambda: self.uv(""))
                tid = self.textures.images.index(img, self.mat_name)
                mode = {"interpolation": interp, "extension": extension}
                self._cache[key] = self.node("IMAGE", [vec], mode=mode, tex=tid, p=image_alpha_flags(node, img)).i
        r = self._cache[key]
        if oname == 'Alpha':
            if isinstance(r, int) and self.nodes[r]["op"] == "CONST":
                return 1.0
            return self.node("ALPHA", [Ref(r, 'color')], kind='float')
        return Ref(r, 'color')

    def _curves(self, node: bpy.types.Node, t: str, oname: str) -> Ref:
        mapping = node.mapping
        mapping.initialize()
        n = 256
        if t == 'ShaderNodeFloatCurve':
            lo, hi = 0.0, 1.0
            lut = []
            for i in range(n):
                x = lo + (hi - lo) * i / (n - 1)
                y = mapping.evaluate(mapping.curves[0], x)
                lut += [y, y, y]
            src = self.value(node, 'Value', kind='float')
        else:
            vec = t == 'ShaderNodeVectorCurve'
            lo, hi = (-1.0, 1.0) if vec else (0.0, 1.0)
            lut = []
            for i in range(n):
                x = lo + (hi - lo) * i / (n - 1)
                if vec:
                    lut += [mapping.evaluate(mapping.curves[k], x) for k in range(3)]
                else:  # per channel after the combined curve, like BKE_curvemapping_evaluate_premulRGBF
                    c = mapping.evaluate(mapping.curves[3], x)
                    lut += [mapping.evaluate(mapping.curves[k], c) for k in range(3)]
            src = self.value(node, 'Color', 'Vector', kind='vector')
        self.luts.append([float(v) for v in lut])
        fac = self.value(node, 'Fac', kind='float') if 'Fac' in node.inputs else 1.0
        r = self.node("LUT", [fac, src], mode={"kind": "CURVES"}, tex=len(self.luts) - 1, p=[lo, hi],
                      kind='float' if t == 'ShaderNodeFloatCurve' else 'color')
        return r
