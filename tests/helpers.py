"""The tests' one import point for shared helpers: scene building, rendering through Blender,
EXR reading, statistics and the Cycles agreement procedure. They live in tools/vxpg_testkit,
which the benchmarks use too (so a benchmark measures what a test bounds); this module puts
tools/ on sys.path and re-exports them, with make_sample_blends (msb) and vxpg_render."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import make_sample_blends as msb  # noqa: E402  (scene-building helpers shared with the generator)
import vxpg_render  # noqa: E402
from vxpg_testkit import SAMPLE_BLENDS  # noqa: E402
from vxpg_testkit.agreement import (PRINCIPLED_CASES, bumped, compare, engine_renders, leaf_cards,  # noqa: E402
                                    lit_room, moving_scene, normal_mapped, principled_sphere, textured_principled)
from vxpg_testkit.child import run_child  # noqa: E402
from vxpg_testkit.exr import layer_pass, read_exr, write_exr  # noqa: E402
from vxpg_testkit.render import render_combined, render_to_exr, scratch_dir  # noqa: E402
from vxpg_testkit.scenes import (byte_image, exported_sample, hdri_world, open_sample, packed_image,  # noqa: E402
                                 scaled_coordinate, sky_scene)
from vxpg_testkit.stats import block_means, chi2_sf, two_sample_block_test  # noqa: E402

__all__ = [
    "ROOT", "SAMPLE_BLENDS", "msb", "vxpg_render",
    "PRINCIPLED_CASES", "bumped", "compare", "engine_renders", "leaf_cards", "lit_room", "moving_scene",
    "normal_mapped", "principled_sphere", "textured_principled",
    "run_child",
    "layer_pass", "read_exr", "write_exr",
    "render_combined", "render_to_exr", "scratch_dir",
    "byte_image", "exported_sample", "hdri_world", "open_sample", "packed_image", "scaled_coordinate",
    "sky_scene",
    "block_means", "chi2_sf", "two_sample_block_test",
]
