"""Scenes far larger than an artist means to make: a million instances (a scatter gone wrong)
builds, renders and frees in bounded time and memory, measured in a fresh process."""
from helpers import run_child


def test_a_million_instances_in_bounded_time_and_memory():
    """Measured here: add 0.3 s, BVH 1.6 s, 0.9 GiB (Embree 0.3 GiB of it) for 10^6 instances of a
    4-triangle mesh; bounds at about 5x."""
    commit_s, render_s, grew, mean = (float(x) for x in run_child("""
        import resource, time
        import numpy as np
        import vxpg_core
        rss = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        before = rss()
        scn = vxpg_core.Scene()
        P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
        mid = scn.add_mesh(P, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]], np.uint32))
        n = 1_000_000
        g = np.stack(np.meshgrid(*[np.arange(100)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(np.float32) * 2
        xf = np.tile(np.eye(4, dtype=np.float32), (n, 1, 1))
        xf[:, :3, 3] = g
        scn.add_instances(mid, xf, [0], np.zeros(n, np.int32), None)
        proj = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1.002, -0.2002], [0, 0, -1, 0]])
        scn.set_camera({"cam_to_world": [[1, 0, 0, 100], [0, 1, 0, 100], [0, 0, 1, 400], [0, 0, 0, 1]],
                        "inv_proj": np.linalg.inv(proj).tolist(), "width": 64, "height": 64})
        scn.add_light({"type": "SUN", "L": [3, 3, 3], "n": [0.3, 0.2, 1]})
        t0 = time.perf_counter()
        scn.commit()
        t1 = time.perf_counter()
        r = vxpg_core.Renderer(scn, {"max_bounces": 2, "guiding": True}, 0)
        r.render(4, 0.0, 0, None)
        t2 = time.perf_counter()
        img = r.passes()["Combined"]
        assert np.isfinite(img).all()
        print("RESULT", t1 - t0, t2 - t1, rss() - before, float(img[..., :3].mean()))
    """, blender=False))
    assert commit_s < 10 and render_s < 20, (commit_s, render_s)
    assert grew < 4.5 * 2 ** 30, f"peak memory grew by {grew / 2 ** 30:.2f} GiB"
    assert mean > 0.01  # the instances are there and lit


def test_a_million_geometry_nodes_instances_render():
    """Through Blender: a Geometry Nodes scatter of 10^6 cubes exports (measured 11.6 s, +1.1 GiB,
    Python's per-instance walk of depsgraph.object_instances dominating) and renders."""
    export_s, grew, instances, spp = (float(x) for x in run_child("""
        import resource, sys, time
        from helpers import msb
        from addon import final_render
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = 'VXPG'
        scene.render.resolution_x = scene.render.resolution_y = 32
        scene.vxpg.samples = 1
        me = bpy.data.meshes.new("Point")
        me.from_pydata([(0, 0, 0)], [], [])
        ob = bpy.data.objects.new("Scatter", me)
        scene.collection.objects.link(ob)
        ng = bpy.data.node_groups.new("Scatter", 'GeometryNodeTree')
        ng.interface.new_socket("Geometry", in_out='OUTPUT', socket_type='NodeSocketGeometry')
        grid = ng.nodes.new("GeometryNodeMeshGrid")
        for k, v in (("Vertices X", 1000), ("Vertices Y", 1000), ("Size X", 100.0), ("Size Y", 100.0)):
            grid.inputs[k].default_value = v
        cube = ng.nodes.new("GeometryNodeMeshCube")
        cube.inputs["Size"].default_value = (0.05, 0.05, 0.05)
        iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
        out = ng.nodes.new("NodeGroupOutput")
        ng.links.new(grid.outputs["Mesh"], iop.inputs["Points"])
        ng.links.new(cube.outputs["Mesh"], iop.inputs["Instance"])
        ng.links.new(iop.outputs["Instances"], out.inputs["Geometry"])
        ob.modifiers.new("Scatter", 'NODES').node_group = ng
        msb.camera((0, -60, 40), (0, 0, 0))
        msb.light("Sun", 'SUN', (0, 0, 10), energy=3.0)
        bpy.context.evaluated_depsgraph_get()
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        bpy.ops.render.render()
        st = final_render.LAST_STATS[-1]
        grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
        print("RESULT", st["export_seconds"], grew, st["instances"], st["spp"])
    """))
    assert instances == 1_000_000 and spp == 1
    assert export_s < 60, f"export took {export_s:.1f} s"
    assert grew < 4 * 2 ** 30, f"peak memory grew by {grew / 2 ** 30:.2f} GiB"
