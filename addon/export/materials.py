"""Shader node trees -> native material dicts.

Supported: Principled, Diffuse, Glossy, Glass, Metallic BSDFs, Emission, Mix Shader (constant
factor, or Geometry->Backfacing for one-sided emitters), Add Shader, RGB and Value inputs.
Anything else makes the material fall back to its viewport colour, with one warning per material.
"""

_BLACK = (0.0, 0.0, 0.0)


class Unsupported(Exception):
    pass


def _side(closures=None, emission=_BLACK):
    return {"closures": list(closures or []), "emission": tuple(emission)}


def _scale(side, w):
    return {"closures": [dict(c, weight=c["weight"] * w) for c in side["closures"]],
            "emission": tuple(e * w for e in side["emission"])}


def _add(a, b):
    return {"closures": a["closures"] + b["closures"],
            "emission": tuple(x + y for x, y in zip(a["emission"], b["emission"]))}


def _linked_from(socket):
    for link in socket.links:
        if link.is_valid and not link.is_muted:
            return link.from_node, link.from_socket
    return None, None


def _input(node, *names):
    for n in names:
        s = node.inputs.get(n)
        if s is not None:
            return s
    raise Unsupported(f"node '{node.name}' has no input {names[0]!r}")


def _value(node, *names):
    """Constant value of an input: its default, or an RGB/Value node feeding it."""
    s = _input(node, *names)
    src, out = _linked_from(s)
    if src is None:
        v = s.default_value
    elif src.bl_idname in ('ShaderNodeRGB', 'ShaderNodeValue'):
        v = out.default_value
    elif src.bl_idname == 'NodeReroute':
        return _value_reroute(src)
    else:
        raise Unsupported(f"input '{s.name}' of '{node.name}' is driven by unsupported node "
                          f"'{src.name}' ({src.bl_idname})")
    try:
        seq = tuple(float(x) for x in v)
        return seq[:3]
    except TypeError:
        return float(v)


def _value_reroute(node):
    src, out = _linked_from(node.inputs[0])
    if src is None:
        raise Unsupported("unconnected reroute")
    if src.bl_idname in ('ShaderNodeRGB', 'ShaderNodeValue'):
        v = out.default_value
        try:
            return tuple(float(x) for x in v)[:3]
        except TypeError:
            return float(v)
    raise Unsupported(f"reroute fed by unsupported node '{src.name}' ({src.bl_idname})")


def _color(node, *names):
    v = _value(node, *names)
    return (v, v, v) if isinstance(v, float) else v


def _is_backfacing(node, socket):
    return node is not None and node.bl_idname == 'ShaderNodeNewGeometry' and socket.identifier == 'Backfacing'


def _shader(socket, depth=0):
    """Return (front_side, back_side) for the shader linked into socket."""
    if depth > 64:
        raise Unsupported("shader graph too deep (cycle?)")
    node, out = _linked_from(socket)
    if node is None:
        return _side(), _side()
    t = node.bl_idname
    if t == 'NodeReroute':
        return _shader(node.inputs[0], depth + 1)
    if t == 'ShaderNodeBsdfPrincipled':
        c = {"kind": "principled", "weight": 1.0, "base": _color(node, "Base Color"),
             "metallic": _value(node, "Metallic"), "roughness": _value(node, "Roughness"),
             "ior": _value(node, "IOR"), "transmission": _value(node, "Transmission Weight", "Transmission")}
        strength = _value(node, "Emission Strength")
        em = tuple(x * strength for x in _color(node, "Emission Color", "Emission"))
        s = _side([c], em)
        return s, s
    if t == 'ShaderNodeBsdfDiffuse':
        s = _side([{"kind": "diffuse", "weight": 1.0, "base": _color(node, "Color")}])
        return s, s
    if t in ('ShaderNodeBsdfAnisotropic', 'ShaderNodeBsdfGlossy'):
        s = _side([{"kind": "glossy", "weight": 1.0, "base": _color(node, "Color"),
                    "roughness": _value(node, "Roughness")}])
        return s, s
    if t == 'ShaderNodeBsdfMetallic':
        s = _side([{"kind": "principled", "weight": 1.0, "base": _color(node, "Base Color"), "metallic": 1.0,
                    "roughness": _value(node, "Roughness")}])
        return s, s
    if t == 'ShaderNodeBsdfGlass':
        s = _side([{"kind": "glass", "weight": 1.0, "base": _color(node, "Color"),
                    "roughness": _value(node, "Roughness"), "ior": _value(node, "IOR")}])
        return s, s
    if t == 'ShaderNodeEmission':
        strength = _value(node, "Strength")
        s = _side([], tuple(x * strength for x in _color(node, "Color")))
        return s, s
    if t == 'ShaderNodeAddShader':
        f1, b1 = _shader(node.inputs[0], depth + 1)
        f2, b2 = _shader(node.inputs[1], depth + 1)
        return _add(f1, f2), _add(b1, b2)
    if t == 'ShaderNodeMixShader':
        fac_socket = node.inputs[0]
        src, src_out = _linked_from(fac_socket)
        f1, b1 = _shader(node.inputs[1], depth + 1)
        f2, b2 = _shader(node.inputs[2], depth + 1)
        if _is_backfacing(src, src_out):
            return f1, b2  # Backfacing = 0 on the front, 1 on the back
        fac = min(1.0, max(0.0, float(_value(node, "Fac"))))
        return (_add(_scale(f1, 1 - fac), _scale(f2, fac)), _add(_scale(b1, 1 - fac), _scale(b2, fac)))
    raise Unsupported(f"shader node '{node.name}' ({t}) is not supported")


def _output_node(tree):
    outs = [n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputMaterial']
    for n in outs:
        if n.is_active_output and n.target in ('ALL', 'CYCLES'):
            return n
    return outs[0] if outs else None


def _fallback(mat):
    """The material's viewport display settings as a Principled closure."""
    if mat is None:
        return _side([{"kind": "principled", "weight": 1.0, "base": (0.8, 0.8, 0.8), "roughness": 0.5}])
    return _side([{"kind": "principled", "weight": 1.0, "base": tuple(mat.diffuse_color)[:3],
                   "metallic": float(mat.metallic), "roughness": float(mat.roughness)}])


def translate(mat):
    """Return (material dict, warning or None)."""
    warning = None
    tree = getattr(mat, "node_tree", None) if mat is not None else None
    uses_nodes = tree is not None and getattr(mat, "use_nodes", True)
    if not uses_nodes:
        front = back = _fallback(mat)
    else:
        try:
            out = _output_node(tree)
            if out is None:
                raise Unsupported("no Material Output node")
            front, back = _shader(out.inputs["Surface"])
            if not front["closures"] and not any(front["emission"]) and not back["closures"] \
                    and not any(back["emission"]):
                if not out.inputs["Surface"].is_linked:
                    raise Unsupported("nothing is connected to the Material Output")
        except Unsupported as e:
            warning = f"VXPG: material '{mat.name}': {e}; using its viewport colour"
            front = back = _fallback(mat)
    sampling = 'AUTO'
    cyc = getattr(mat, "cycles", None)
    if cyc is not None:
        sampling = getattr(cyc, "emission_sampling", 'AUTO')
    if sampling == 'AUTO':  # sample exactly the sides that emit (Backfacing idiom -> front only)
        f_em, b_em = any(front["emission"]), any(back["emission"])
        sampling = {(True, True): 'BOTH', (True, False): 'FRONT', (False, True): 'BACK'}.get((f_em, b_em), 'NONE')
    elif sampling == 'FRONT_BACK':
        sampling = 'BOTH'
    return {"front": front, "back": back, "emission_sampling": sampling}, warning


class MaterialTable:
    """bpy Material -> native material id; id 0 is the default grey for empty slots."""

    def __init__(self, scn, report):
        self._scn = scn
        self._report = report
        self._ids = {}
        default, _ = translate(None)
        self._scn.add_material(default)

    @staticmethod
    def key(mat):
        return mat.original.as_pointer() if mat.original else mat.as_pointer()

    def update(self, mat):
        """Re-translate an edited material in place (viewport sync); False if it is not in use."""
        key = self.key(mat)
        mid = self._ids.get(key)
        if mid is None:
            return False
        d, warning = translate(mat)
        if warning:
            self._report.warn(("mat", key, warning), warning)
        self._scn.set_material(mid, d)
        return True

    def index(self, mat):
        if mat is None:
            return 0
        key = self.key(mat)
        mid = self._ids.get(key)
        if mid is None:
            d, warning = translate(mat)
            if warning:
                self._report.warn(("mat", key), warning)
            mid = self._scn.add_material(d)
            self._ids[key] = mid
        return mid
