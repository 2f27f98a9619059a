"""The test and benchmark toolkit: what tests/ and bench/ both need, written once.

A benchmark that reports a quantity and the test that asserts it must measure it the same way;
two copies drift (they did: two EXR readers, one returning rows bottom-up and one top-down, and a
benchmark reaching into tests/ for its scenes). So the scene factories, the EXR reader, the image
statistics and the VXPG-against-Cycles agreement procedure live here, and tests/helpers.py and
bench/common.py only import from this package.

Modules, one concern each:
    exr        the one EXR reader (row order chosen by the caller), layer_pass, read_combined
    stats      image statistics: block means, the Welch block test, chi-square tail, relMSE, FLIP
    scenes     scene factories: sample .blends, sky and HDRI worlds, packed images, bench .blends
    render     renders through bpy.ops.render.render into scratch EXRs, read back with exr
    agreement  the scenes whose agreement with Cycles tests assert and bench_fidelity reports,
               and how both render and compare them
    child      a fresh Python with bpy and the add-on, for measurements that need their own process

Importing the package or any module does not import bpy, OpenEXR or scipy: the functions that
need them import them, so benchmark drivers that never touch bpy in their own process (they run
the CLI in subprocesses) import this package too. tools/ must be on sys.path (tests/helpers.py
and bench/common.py put it there); tools/ is not part of the extension zip.
"""
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SAMPLE_BLENDS = os.path.join(ROOT, "sample_blends")
