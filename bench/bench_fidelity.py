"""Scene fidelity against Cycles, one row per feature: the generated scenes of
tests/test_textures.py, test_principled.py and test_motion.py (tools/vxpg_testkit/agreement.py,
where the tests take them from) and sample_blends/interior.blend, rendered by VXPG and Cycles in
this process (same samples, several seeds, agreement.engine_renders as the tests); reports the
relative difference of the image mean per channel and how many 8x8 blocks fail the Welch test.
Results: bench/results/fidelity.md.

    build/venv313/bin/python bench/bench_fidelity.py [--seeds N] [--spp N] [--only LABEL-SUBSTRING] [--convert-first]
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import addon  # noqa: E402
from common import machine, md_table, write_report  # noqa: E402  (puts tools/ on sys.path)
from vxpg_testkit import agreement  # noqa: E402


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
    def interior(scene):
        bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "interior.blend"))
        s = bpy.context.scene
        s.render.resolution_x, s.render.resolution_y = 96, 54

    cases = [("image texture + roughness map + ramp/HSV walls", agreement.textured_principled),
             ("normal map (tangent space)", agreement.normal_mapped),
             ("bump (sine height)", agreement.bumped),
             ("alpha leaf cards (transparent shadows)", agreement.leaf_cards),
             ("motion blur (centre shutter)", lambda sc: agreement.moving_scene(sc, 'CENTER')),
             ("interior.blend (HDRI, textures, glass, DOF)", interior)]
    cases += [(f"8-bit sRGB checker 64² floor under an HDRI, {i}{' as emission' if e else ''}",
               lambda sc, i=i, e=e: agreement.checker_floor_hdri(sc, i, e))
              for i, e in (("Linear", False), ("Closest", False), ("Cubic", False), ("Linear", True))]
    cases += [(f"Principled {k}", lambda sc, k=k: agreement.principled_sphere(sc, k))
              for k in agreement.PRINCIPLED_CASES]
    rows = []
    for label, build in [c for c in cases if only is None or only in c[0]]:
        v, c, t, crit, _ = agreement.compare(agreement.engine_renders(build, seeds, spp))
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
