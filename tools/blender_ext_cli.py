"""Blender's own extension CLI (`blender_ext.py`), found inside the PyPI bpy package.

`make extension` runs `python tools/blender_ext_cli.py build --source-dir . --output-dir dist`
and the tests call `find()`, so the README's command and the tests use one lookup. The file
lives at <bpy>/<version>/scripts/addons_core/bl_pkg/cli/blender_ext.py; once bpy is imported,
`bpy.__file__` points into <bpy>/<version>/scripts/modules/bpy/, so the path is taken from
Blender's own `system_resource('SCRIPTS')` and, failing that, searched upwards from bpy.
"""
import glob
import os
import runpy
import sys

REL = os.path.join("addons_core", "bl_pkg", "cli", "blender_ext.py")


def find():
    """Absolute path of blender_ext.py for the bpy importable here; FileNotFoundError if none."""
    import bpy
    hits = [os.path.join(bpy.utils.system_resource('SCRIPTS'), REL)]
    d = os.path.dirname(bpy.__file__)
    for _ in range(5):  # <bpy>/<version>/scripts/modules/bpy -> ... -> site-packages
        hits += glob.glob(os.path.join(d, "scripts", REL)) + glob.glob(os.path.join(d, "*", "scripts", REL))
        d = os.path.dirname(d)
    for h in hits:
        if os.path.isfile(h):
            return os.path.abspath(h)
    raise FileNotFoundError(f"Blender's extension CLI ({REL}) was not found near {bpy.__file__}")


def main(argv):
    try:
        cli = find()
    except (ImportError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    sys.argv = [cli] + list(argv)
    try:
        runpy.run_path(cli, run_name="__main__")
    except SystemExit as e:
        if e.code is None or isinstance(e.code, int):
            return e.code or 0
        print(e.code, file=sys.stderr)  # sys.exit("message")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
