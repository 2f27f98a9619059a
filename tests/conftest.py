"""pytest set-up: headless Blender (PyPI bpy) with the add-on registered from this checkout."""
import os
import sys
import tempfile

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="vxpg_blender_user_"))

import bpy  # noqa: E402
import pytest  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import atexit  # noqa: E402

import addon  # noqa: E402

addon.register()
# Blender 4.5's bpy module deadlocks at exit while a PropertyGroup with an update= callback is
# still registered; unregistering first lets the test process exit.
atexit.register(addon.unregister)


@pytest.fixture
def empty_scene():
    """A fresh empty file with VXPG selected (the add-on's classes survive read_homefile)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = 'VXPG'
    return scene
