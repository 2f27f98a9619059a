"""World -> constant background radiance (colour x strength). HDRI worlds: a later issue."""


def export_world(scn, scene, report):
    w = scene.world
    if w is None:
        scn.set_world([0.0, 0.0, 0.0])
        return
    color = tuple(w.color)[:3]
    tree = getattr(w, "node_tree", None)
    if tree is not None and getattr(w, "use_nodes", True):
        out = next((n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputWorld' and n.is_active_output), None)
        if out is None:
            out = next((n for n in tree.nodes if n.bl_idname == 'ShaderNodeOutputWorld'), None)
        color = (0.0, 0.0, 0.0)
        if out is not None and out.inputs["Surface"].is_linked:
            node = out.inputs["Surface"].links[0].from_node
            if node.bl_idname == 'ShaderNodeBackground':
                c_in, s_in = node.inputs["Color"], node.inputs["Strength"]
                if c_in.is_linked or s_in.is_linked:
                    report.warn("world", f"VXPG: world '{w.name}': textures on the Background are not supported "
                                "yet; using its unconnected colour")
                color = tuple(x * s_in.default_value for x in tuple(c_in.default_value)[:3])
            else:
                report.warn("world", f"VXPG: world '{w.name}': node '{node.name}' is not supported; "
                            "using the world viewport colour")
                color = tuple(w.color)[:3]
    scn.set_world([float(c) for c in color])
