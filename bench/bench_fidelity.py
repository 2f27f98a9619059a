"""Scene fidelity against Cycles, one row per feature: the generated test scenes of
tests/test_textures.py, test_principled.py, test_motion.py and sample_blends/interior.blend, rendered
by VXPG and Cycles in this process (same samples, several seeds); reports the relative difference
of the image mean per channel and how many 8x8 blocks fail the Welch test.
Results: bench/results/fidelity.md.

    build/venv313/bin/python bench/bench_fidelity.py [--seeds N] [--spp N] [--only LABEL-SUBSTRING] [--convert-first]
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import addon  # noqa: E402
from common import machine, md_table, write_report  # noqa: E402


def main():
    seeds = int(sys.argv[sys.argv.index("--seeds") + 1]) if "--seeds" in sys.argv else 4
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None  # substring of a label
    convert_first = "--convert-first" in sys.argv
    spp = int(sys.argv[sys.argv.index("--spp") + 1]) if "--spp" in sys.argv else 32
    addon.register()
    if convert_first:  # the texture behaviour before 2026-12: 8-bit sRGB texels decoded, then interpolated
        from addon.export import textures as tex_mod
        srgb_lut = tex_mod._SRGB_LUT
        orig = tex_mod.decode_table
        tex_mod.decode_table = lambda cs: (srgb_lut, False, False) if orig(cs)[2] else orig(cs)
    import test_motion
    import test_principled
    import test_textures
    from helpers import render_combined, two_sample_block_test

    def principled(case):
        params = dict(test_principled.CASES[case])
        dist = params.pop("_distribution", None)
        color = params.pop("_color", (0.6, 0.35, 0.2))

        def build(scene):
            test_textures.lit_room(scene)
            test_textures.msb.quad("Floor", (-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0),
                                   test_textures.msb.material("Floor", "diffuse", color=(0.4, 0.4, 0.4)))
            m = test_textures.msb.material("P", "principled", color=color, **params)
            if dist:
                m.node_tree.nodes["Principled BSDF"].distribution = dist
            bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.8, location=(0, 0, 0.8))
            ob = bpy.context.active_object
            ob.data.materials.append(m)
            ob.data.shade_smooth()
        return build

    def interior(scene):
        bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "interior.blend"))
        s = bpy.context.scene
        s.render.resolution_x, s.render.resolution_y = 96, 54

    cases = [("image texture + roughness map + ramp/HSV walls", test_textures.textured_principled),
             ("normal map (tangent space)", test_textures.normal_mapped),
             ("bump (sine height)", test_textures.bumped),
             ("alpha leaf cards (transparent shadows)", test_textures.leaf_cards),
             ("motion blur (centre shutter)", lambda sc: test_motion.moving_scene(sc, 'CENTER')),
             ("interior.blend (HDRI, textures, glass, DOF)", interior)]
    cases += [(f"8-bit sRGB checker 64² floor under an HDRI, {i}{' as emission' if e else ''}",
               lambda sc, i=i, e=e: test_textures.checker_floor_hdri(sc, i, e))
              for i, e in (("Linear", False), ("Closest", False), ("Cubic", False), ("Linear", True))]
    cases += [(f"Principled {k}", principled(k)) for k in test_principled.CASES]
    rows = []
    for label, build in [c for c in cases if only is None or only in c[0]]:
        imgs = {"VXPG": [], "CYCLES": []}
        for engine in imgs:
            for s in range(seeds):
                bpy.ops.wm.read_homefile(use_empty=True)
                scene = bpy.context.scene
                build(scene)
                scene = bpy.context.scene
                imgs[engine].append(render_combined(scene, engine, samples=spp, seed=s + 1))
        v = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["VXPG"]], axis=0)
        c = np.mean([x.reshape(-1, 3).mean(0) for x in imgs["CYCLES"]], axis=0)
        t, crit, m = two_sample_block_test(imgs["VXPG"], imgs["CYCLES"], b=8, alpha=0.01)
        diff = (v / c - 1) * 100
        rows.append([label, " / ".join(f"{d:+.2f}" for d in diff), f"{int((t > crit).sum())} / {t.size}"])
        print(rows[-1], flush=True)
    info = machine()
    md = ["# Scene fidelity vs Cycles (same process, same samples)\n",
          f"Machine: {info['cpu']}, {info['cores']} cores. {seeds} seeds x {spp} spp per engine and scene; "
          "scenes from tests/ (48x48) and sample_blends/interior.blend (96x54). Mean difference = VXPG mean / "
          "Cycles mean - 1 per channel (R / G / B); blocks = 8x8 blocks whose Welch t exceeds the "
          "Bonferroni-corrected 1 % bound.\n",
          md_table(["scene / feature", "mean difference % (R / G / B)", "blocks failing"], rows),
          f"\nRerun: `build/venv313/bin/python bench/bench_fidelity.py --seeds {seeds} --spp {spp}"
          f"{' --only ' + repr(only) if only else ''}{' --convert-first' if convert_first else ''}`"
          + ("; --convert-first: 8-bit sRGB texels decoded before interpolation, as VXPG did before it "
             "matched Cycles' order" if convert_first else "") + "\n"]
    import re
    name = "fidelity" if only is None else "fidelity-" + re.sub(r"\W+", "-", only).strip("-").lower()
    write_report(name + ("-convert-first" if convert_first else ""), md)
    addon.unregister()
    os._exit(0)


if __name__ == "__main__":
    main()
