"""Shader node trees -> native material dicts.

Shaders: Principled (base, metallic, roughness, IOR, transmission, emission, alpha), Diffuse,
Glossy, Metallic, Glass, Emission, Transparent, Mix Shader (any factor, incl. textures and the
Geometry->Backfacing idiom for one-sided emitters), Add Shader. Their inputs may be constants or
texture / utility node graphs (shader_graph.py). An unsupported shader node makes the material
fall back to its viewport colour; approximations (e.g. a Bump node ignored) keep the material.
Either way one warning per material is reported.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, TypeVar

from .shader_graph import GraphBuilder, Ref, Unsupported, is_const
from .textures import TextureTable

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable

    import bpy
    import vxpg_core

    from . import ExportReport
    from .shader_graph import TextureContext, Value

_T = TypeVar("_T")

_BLACK = (0.0, 0.0, 0.0)


def _side(closures: Iterable[dict[str, Any]] | None = None, emission: Value = _BLACK, transparency: Value = _BLACK,
          normal: Value | None = None) -> dict[str, Any]:
    return {"closures": list(closures or []), "emission": emission, "transparency": transparency, "normal": normal}


class _Translator:
    """One material's node tree -> front/back sides (closures, emission, transparency, normal)."""

    def __init__(self, g: GraphBuilder) -> None:
        self.g = g

    def scale(self, side: dict[str, Any], w: Value) -> dict[str, Any]:
        g = self.g
        return {"closures": [dict(c, weight=g.mul(c["weight"], w)) for c in side["closures"]],
                "emission": g.mul(side["emission"], w), "transparency": g.mul(side["transparency"], w),
                "normal": side["normal"]}

    def add(self, a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
        g = self.g
        return {"closures": a["closures"] + b["closures"], "emission": g.add(a["emission"], b["emission"]),
                "transparency": g.add(a["transparency"], b["transparency"]), "normal": a["normal"] or b["normal"]}

    def anisotropy(self, c: dict[str, Any], node: bpy.types.Node, amount: str, rotation: str) -> None:
        """Anisotropic roughness along the Tangent input (default: radial around the object's Z,
        which needs the graph's shading context, so a graph is always created)."""
        if amount not in node.inputs:
            return
        a = self.g.value(node, amount, kind='float')
        if is_const(a) and a <= 0:
            if is_const(a) and a < 0:
                self.g.note(f"'{node.name}': negative anisotropy is rendered as 0")
            return
        c["anisotropic"] = a
        c["aniso_rotation"] = self.g.value(node, rotation, kind='float') if rotation in node.inputs else 0.0
        t = node.inputs.get("Tangent")
        if t is not None and t.is_linked:
            c["tangent"] = self.g.socket_value(t, 'vector')
        else:
            self.g.ref(0.0)  # non-empty graph: evaluated with a shading context

    def normal(self, node: bpy.types.Node) -> Value | None:
        s = node.inputs.get("Normal")
        if s is not None and s.is_linked:
            return self.g.socket_value(s, 'vector')
        return None

    def shader(self, socket: bpy.types.NodeSocket, depth: int = 0) -> tuple[dict[str, Any], dict[str, Any]]:
        """(front side, back side) of the shader linked into socket."""
        g = self.g
        if depth > 64:
            raise Unsupported("shader graph too deep (cycle?)")
        node, out = g.linked_from(socket)
        if node is None:
            return _side(), _side()
        t = node.bl_idname
        col = lambda *n: g.value(node, *n, kind='color')  # noqa: E731
        val = lambda *n: g.value(node, *n, kind='float')  # noqa: E731
        if t == 'NodeReroute':
            return self.shader(node.inputs[0], depth + 1)
        ms = getattr(node, "distribution", 'MULTI_GGX') == 'MULTI_GGX'
        if getattr(node, "distribution", 'GGX') not in ('GGX', 'MULTI_GGX'):
            g.note(f"'{node.name}': {node.distribution} distribution is rendered as GGX")
        if t == 'ShaderNodeBsdfPrincipled':
            c = {"kind": "principled", "weight": 1.0, "base": col("Base Color"), "metallic": val("Metallic"),
                 "roughness": val("Roughness"), "ior": val("IOR"),
                 "transmission": val("Transmission Weight", "Transmission"), "multiscatter": ms}
            em = g.mul(col("Emission Color", "Emission"), val("Emission Strength"))
            s = _side([c], em, normal=self.normal(node))
            self.anisotropy(c, node, "Anisotropic", "Anisotropic Rotation")
            for name, default in (("Sheen Weight", 0.0), ("Subsurface Weight", 0.0), ("Thin Film Thickness", 0.0)):
                sock = node.inputs.get(name)
                if sock is not None and (sock.is_linked or abs(float(sock.default_value) - default) > 1e-6):
                    g.note(f"Principled '{node.name}': {name.rsplit(' ', 1)[0].lower()} is not rendered yet")
            level = node.inputs.get("Specular IOR Level") or node.inputs.get("IOR Level")
            if level is not None and (level.is_linked or abs(float(level.default_value) - 0.5) > 1e-6):
                g.note(f"Principled '{node.name}': Specular IOR Level is rendered at 0.5")
            if "Specular Tint" in node.inputs:
                c["specular_tint"] = col("Specular Tint")
            if "Coat Weight" in node.inputs:
                cw = val("Coat Weight")
                if not (is_const(cw) and cw <= 0):
                    c.update(coat_weight=cw, coat_roughness=val("Coat Roughness"), coat_ior=val("Coat IOR"),
                             coat_tint=col("Coat Tint"))
                    cn = node.inputs.get("Coat Normal")
                    if cn is not None and cn.is_linked:
                        g.note(f"Principled '{node.name}': the coat uses the base normal")
            alpha = val("Alpha")
            if not (is_const(alpha) and alpha >= 1.0):  # Cycles: mix with a Transparent BSDF by alpha
                alpha = g.clamp01(alpha)
                s = self.add(self.scale(s, alpha), _side(transparency=g.mul((1.0, 1.0, 1.0), g.one_minus(alpha))))
            return s, s
        if t == 'ShaderNodeBsdfDiffuse':
            s = _side([{"kind": "diffuse", "weight": 1.0, "base": col("Color")}], normal=self.normal(node))
            return s, s
        if t in ('ShaderNodeBsdfAnisotropic', 'ShaderNodeBsdfGlossy'):
            c = {"kind": "glossy", "weight": 1.0, "base": col("Color"), "roughness": val("Roughness"),
                 "multiscatter": ms}
            self.anisotropy(c, node, "Anisotropy", "Rotation")
            s = _side([c], normal=self.normal(node))
            return s, s
        if t == 'ShaderNodeBsdfMetallic':
            s = _side([{"kind": "principled", "weight": 1.0, "base": col("Base Color"), "metallic": 1.0,
                        "roughness": val("Roughness"), "multiscatter": ms}], normal=self.normal(node))
            return s, s
        if t == 'ShaderNodeBsdfGlass':
            s = _side([{"kind": "glass", "weight": 1.0, "base": col("Color"), "roughness": val("Roughness"),
                        "ior": val("IOR"), "multiscatter": ms}], normal=self.normal(node))
            return s, s
        if t == 'ShaderNodeBsdfTransparent':
            s = _side(transparency=col("Color"))
            return s, s
        if t == 'ShaderNodeEmission':
            s = _side([], g.mul(col("Color"), val("Strength")))
            return s, s
        if t == 'ShaderNodeAddShader':
            f1, b1 = self.shader(node.inputs[0], depth + 1)
            f2, b2 = self.shader(node.inputs[1], depth + 1)
            return self.add(f1, f2), self.add(b1, b2)
        if t == 'ShaderNodeMixShader':
            src, src_out = g.linked_from(node.inputs[0])
            f1, b1 = self.shader(node.inputs[1], depth + 1)
            f2, b2 = self.shader(node.inputs[2], depth + 1)
            if src is not None and src.bl_idname == 'ShaderNodeNewGeometry' and src_out.identifier == 'Backfacing':
                return f1, b2  # Backfacing = 0 on the front, 1 on the back
            fac = g.clamp01(g.socket_value(node.inputs[0], 'float'))
            inv = g.one_minus(fac)
            return (self.add(self.scale(f1, inv), self.scale(f2, fac)), self.add(self.scale(b1, inv), self.scale(b2, fac)))
        raise Unsupported(f"shader node '{node.name}' ({t}) is not supported")


def _output_node(tree: bpy.types.NodeTree) -> bpy.types.Node | None:
    outs = [n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputMaterial']
    for n in outs:
        if n.is_active_output and n.target in ('ALL', 'CYCLES'):
            return n
    return outs[0] if outs else None


def _fallback(mat: bpy.types.Material | None) -> dict[str, Any]:
    """The material's viewport display settings as a Principled closure."""
    if mat is None:
        return _side([{"kind": "principled", "weight": 1.0, "base": (0.8, 0.8, 0.8), "roughness": 0.5}])
    return _side([{"kind": "principled", "weight": 1.0, "base": tuple(mat.diffuse_color)[:3],
                   "metallic": float(mat.metallic), "roughness": float(mat.roughness)}])


def _resolve(g: GraphBuilder, side: dict[str, Any]) -> dict[str, Any]:
    """Python values -> what the binding reads: constants, or {"ref": node index}."""
    def v(x: Any) -> Any:
        return {"ref": g.ref(x)} if isinstance(x, Ref) else x

    closures = [{k: v(x) for k, x in c.items()} for c in side["closures"]]
    for c in closures:
        for k in ("base", "specular_tint", "coat_tint"):
            if k in c and not isinstance(c[k], dict):
                c[k] = tuple(c[k]) if isinstance(c[k], (tuple, list)) else (c[k],) * 3
    out: dict[str, Any] = {"closures": closures}
    for k in ("emission", "transparency"):
        x = side[k]
        out[k] = v(x) if isinstance(x, Ref) else (tuple(x) if isinstance(x, (tuple, list)) else (float(x),) * 3)
    if side["normal"] is not None:
        out["normal"] = {"ref": g.ref(side["normal"])}
    return out


def _emits(side: dict[str, Any]) -> bool:
    e = side["emission"]
    return isinstance(e, dict) or any(e)


class _NoTextures:
    """Context for translating without a scene (the default material)."""
    images = None

    def uv_layer_id(self, name: str) -> int:
        return 0


def translate(mat: bpy.types.Material | None, ctx: TextureContext | None = None
              ) -> tuple[dict[str, Any], str | None, tuple[frozenset[str], frozenset[str]]]:
    """Return (material dict, warning or None, (uv layer names, tangent layer names))."""
    ctx = ctx or _NoTextures()
    warning = None
    tree = getattr(mat, "node_tree", None) if mat is not None else None
    uses_nodes = tree is not None and getattr(mat, "use_nodes", True)
    g = GraphBuilder(mat.name if mat is not None else "", ctx, None)
    if not uses_nodes:
        front = back = _fallback(mat)
    else:
        try:
            out = _output_node(tree)
            if out is None:
                raise Unsupported("no Material Output node")
            front, back = _Translator(g).shader(out.inputs["Surface"])
            empty = lambda s: not s["closures"] and is_const(s["emission"]) and not any(s["emission"]) \
                and is_const(s["transparency"]) and not any(s["transparency"])  # noqa: E731
            if empty(front) and empty(back) and not out.inputs["Surface"].is_linked:
                raise Unsupported("nothing is connected to the Material Output")
            if g.notes:
                warning = f"VXPG: material '{mat.name}': " + "; ".join(g.notes)
        except Unsupported as e:
            warning = f"VXPG: material '{mat.name}': {e}; using its viewport colour"
            g = GraphBuilder(mat.name, ctx, None)
            front = back = _fallback(mat)
    front, back = _resolve(g, front), _resolve(g, back)
    sampling = 'AUTO'
    cyc = getattr(mat, "cycles", None)
    if cyc is not None:
        sampling = getattr(cyc, "emission_sampling", 'AUTO')
    if sampling == 'AUTO':  # sample exactly the sides that emit (Backfacing idiom -> front only)
        f_em, b_em = _emits(front), _emits(back)
        sampling = {(True, True): 'BOTH', (True, False): 'FRONT', (False, True): 'BACK'}.get((f_em, b_em), 'NONE')
    elif sampling == 'FRONT_BACK':
        sampling = 'BOTH'
    d = {"front": front, "back": back, "emission_sampling": sampling, "graph": g.graph()}
    return d, warning, (frozenset(g.uv_names), frozenset(g.tangent_names))


class MaterialTable:
    """bpy Material -> native material id; id 0 is the default grey for empty slots. Also owns
    the scene's image table and UV-layer ids (materials name UV layers; meshes export them)."""

    def __init__(self, scn: vxpg_core.Scene, report: ExportReport, texture_limit: int | None = None) -> None:
        self._scn = scn
        self._report = report
        self._ids: dict[int, int] = {}  # material key -> native id
        self._needs: dict[int, tuple[frozenset[str], frozenset[str]]] = {0: (frozenset(), frozenset())}
        self._uv_ids = {"": 0}
        self.images = TextureTable(scn, report, limit_bytes=texture_limit)
        self.any_emission = False  # textured emitters are not light-sampled: no "no lights" warning
        default, _, _ = translate(None)
        self._scn.add_material(default)

    def uv_layer_id(self, name: str) -> int:
        """Scene-wide id of a UV layer name ("" = each mesh's active render layer)."""
        if name not in self._uv_ids:
            self._uv_ids[name] = len(self._uv_ids)
        return self._uv_ids[name]

    def uv_layer_names(self) -> dict[str, int]:
        return dict(self._uv_ids)

    def needs(self, mids: Iterable[int]) -> tuple[set[str], set[str]]:
        """(UV layer names, tangent layer names) the materials mids read."""
        uvs: set[str] = set()
        tans: set[str] = set()
        for m in mids:
            u, t = self._needs.get(m, (frozenset(), frozenset()))
            uvs |= u
            tans |= t
        return uvs, tans

    @staticmethod
    def key(mat: bpy.types.Material) -> int:
        return mat.original.as_pointer() if mat.original else mat.as_pointer()

    def _translate(self, mat: bpy.types.Material) -> tuple[dict[str, Any], tuple[frozenset[str], frozenset[str]]]:
        d, warning, needs = translate(mat, self)
        self.any_emission |= _emits(d["front"]) or _emits(d["back"])
        if warning:
            self._report.warn(("mat", self.key(mat), warning), warning)
        return d, needs

    def _checked(self, mat: bpy.types.Material,
                 send: Callable[[dict[str, Any]], _T]) -> tuple[_T, tuple[frozenset[str], frozenset[str]]]:
        """send(d) with the material's dict; if the core refuses it (e.g. a graph over its node
        limit), that material alone falls back to the default grey, with its name in a warning,
        instead of the whole render failing."""
        d, needs = self._translate(mat)
        try:
            return send(d), needs
        except ValueError as e:
            self._report.warn(("mat", self.key(mat), "refused"),
                              f"VXPG: material '{mat.name}' cannot be rendered ({e}); rendering it grey")
            return send(translate(None)[0]), (frozenset(), frozenset())

    def update(self, mat: bpy.types.Material) -> bool:
        """Re-translate an edited material in place (viewport sync); False if it is not in use."""
        mid = self._ids.get(self.key(mat))
        if mid is None:
            return False
        _, needs = self._checked(mat, lambda d: self._scn.set_material(mid, d))
        self._needs[mid] = needs
        return True

    def index(self, mat: bpy.types.Material | None) -> int:
        if mat is None:
            return 0
        key = self.key(mat)
        mid = self._ids.get(key)
        if mid is None:
            mid, needs = self._checked(mat, self._scn.add_material)
            self._ids[key] = mid
            self._needs[mid] = needs
        return mid
