"""The distributable: build the extension zip with Blender's own CLI, validate it, check what it
ships, then install it into a fresh Blender (subprocess, empty user resources) and render."""
import glob
import re
import shlex
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import pytest

from helpers import ROOT

sys.path.insert(0, os.path.join(ROOT, "tools"))
import blender_ext_cli as blender_ext_cli_module  # noqa: E402

try:
    import tomllib
except ImportError:  # pragma: no cover  (Python < 3.11)
    tomllib = None

MANIFEST = os.path.join(ROOT, "blender_manifest.toml")



def blender_ext_cli():
    """Blender's extension CLI inside the bpy package, found by the helper `make extension` uses."""
    return blender_ext_cli_module.find()


def manifest():
    with open(MANIFEST, "rb") as f:
        return tomllib.load(f)


def manifest_wheels():
    return [os.path.normpath(w) for w in manifest()["wheels"]]


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    missing = [w for w in manifest_wheels() if not os.path.isfile(os.path.join(ROOT, w))]
    assert not missing, (f"wheels listed in blender_manifest.toml are missing: {missing}; build them first with "
                         "`make build/.installed313 build/.installed311` in the repository root")
    out = tmp_path_factory.mktemp("ext")
    r = subprocess.run([sys.executable, blender_ext_cli(), "build", "--source-dir", ROOT, "--output-dir", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"blender_ext build failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    zips = glob.glob(str(out / "*.zip"))
    m = manifest()
    assert zips == [str(out / f"{m['id']}-{m['version']}.zip")], (zips, r.stdout[-1000:])
    return zips[0]


def test_manifest_wheels_present():
    m = manifest()
    assert m["id"] == "vxpg" and m["type"] == "add-on"
    wheels = manifest_wheels()
    tags = sorted(os.path.basename(w).split("-")[2] for w in wheels)
    assert tags == ["cp311", "cp313"], wheels
    missing = [w for w in wheels if not os.path.isfile(os.path.join(ROOT, w))]
    assert not missing, (f"wheels/ lacks {missing}; build them with "
                         "`make build/.installed313 build/.installed311` in the repository root")


def test_zip_validates_and_contents(extension_zip):
    r = subprocess.run([sys.executable, blender_ext_cli(), "validate", extension_zip],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"blender_ext validate failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    with zipfile.ZipFile(extension_zip) as z:
        names = z.namelist()
        infos = {i.filename: i for i in z.infolist()}
    for required in ("blender_manifest.toml", "__init__.py", "addon/__init__.py", "addon/engine.py",
                     "addon/final_render.py", "addon/export/__init__.py"):
        assert required in names, f"{required} missing from the zip: {sorted(names)}"
    for w in manifest_wheels():
        arc = w.replace(os.sep, "/")
        assert arc in names, f"{arc} missing from the zip"
        assert infos[arc].file_size == os.path.getsize(os.path.join(ROOT, w)), f"{arc} differs from wheels/"
    for prefix in ("tests/", "native/", "build/", "tools/", "bench/", "sample_blends/", "dist/", ".git/"):
        assert not [n for n in names if n.startswith(prefix)], f"{prefix} shipped in the extension zip"


def test_zip_has_no_development_files(extension_zip):
    """Only what Blender needs ships: an allowlist, so a new top-level folder is caught too."""
    with zipfile.ZipFile(extension_zip) as z:
        names = z.namelist()
    allowed = ("__init__.py", "blender_manifest.toml", "LICENSE")
    extra = [n for n in names if n not in allowed and not n.startswith(("addon/", "wheels/"))]
    dev_files = [n for n in names if ".pytest_cache/" in n or "__pycache__/" in n or n.endswith(".pyc")]
    assert not extra and not dev_files, (f"files outside the add-on shipped in the extension zip: {extra + dev_files}; "
                                         "add them to [build] paths_exclude_pattern in blender_manifest.toml")


INSTALL_SCRIPT = textwrap.dedent(r'''
    import importlib.machinery, json, os, sys, traceback
    zip_path, user_dir, out_path, tools_dir = sys.argv[1:5]
    assert os.environ["BLENDER_USER_RESOURCES"] == user_dir
    # Hide the development copy of vxpg_core (pip-installed next to bpy in this venv): the add-on
    # must load the wheel the extension installed.
    dev_site = {os.path.realpath(p) for p in sys.path if os.path.isdir(os.path.join(p, "vxpg_core"))}

    class ExtensionCoreOnly:
        def find_spec(self, name, path=None, target=None):
            if name != "vxpg_core":
                return None
            paths = [p for p in sys.path if os.path.realpath(p) not in dev_site]
            spec = importlib.machinery.PathFinder.find_spec(name, paths)
            if spec is None:
                raise ImportError("vxpg_core not found outside the development venv")
            return spec

    sys.meta_path.insert(0, ExtensionCoreOnly())
    res = {"ok": False}


    def engines():
        """Render engines selectable now (a scene's engine enum only accepts registered ones)."""
        import bpy
        r = bpy.context.scene.render
        old, ok = r.engine, []
        for e in ("VXPG", "CYCLES", "BLENDER_WORKBENCH"):
            try:
                r.engine = e
                ok.append(e)
            except TypeError:
                pass
        r.engine = old
        return sorted(ok)

    try:
        import bpy
        res["blender"] = bpy.app.version_string
        res["install"] = sorted(bpy.ops.extensions.package_install_files(
            filepath=zip_path, repo="user_default", enable_on_install=True))
        res["engines"] = engines()
        res["addons"] = sorted(bpy.context.preferences.addons.keys())
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        scene.render.engine = "VXPG"
        scene.render.resolution_x = scene.render.resolution_y = 24
        scene.render.resolution_percentage = 100
        scene.vxpg.samples = 2
        bpy.ops.mesh.primitive_plane_add(size=20)
        mat = bpy.data.materials.new("Grey")
        bpy.context.active_object.data.materials.append(mat)
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        scene.collection.objects.link(cam)
        cam.location = (0, 0, 5)
        scene.camera = cam
        lamp = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
        lamp.data.energy = 3.0
        scene.collection.objects.link(lamp)
        ims = scene.render.image_settings
        if hasattr(ims, "media_type"):
            ims.media_type = "MULTI_LAYER_IMAGE"
        ims.file_format = "OPEN_EXR_MULTILAYER"
        ims.color_depth = "32"
        scene.render.use_file_extension = False
        scene.render.filepath = out_path
        bpy.ops.render.render(write_still=True)
        import vxpg_core
        res["vxpg_core"] = os.path.realpath(vxpg_core.__file__)
        fr = [m for n, m in sys.modules.items() if n.endswith(".addon.final_render")]
        res["final_render_modules"] = sorted(m.__name__ for m in fr)
        res["stats"] = [{k: s[k] for k in ("spp", "resolution", "cancelled")} for m in fr for s in m.LAST_STATS]
        import numpy as np
        sys.path.append(tools_dir)  # the tests' EXR reader (numpy and OpenEXR only, no vxpg_core)
        from vxpg_testkit.exr import read_combined
        rgb = read_combined(out_path)
        res["mean"] = float(rgb.mean())
        res["finite"] = bool(np.isfinite(rgb).all())
        # Disabling must unregister cleanly (and lets Blender 4.5 exit, see conftest notes).
        res["disable"] = sorted(bpy.ops.preferences.addon_disable(module="bl_ext.user_default.vxpg"))
        res["engines_after_disable"] = engines()
        res["scene_vxpg_after_disable"] = hasattr(bpy.types.Scene, "vxpg")
        res["ok"] = True
    except BaseException as e:
        res["error"] = "".join(traceback.format_exception(e))[-3000:]
    print(json.dumps(res), flush=True)
''')


def test_install_zip_in_fresh_blender(extension_zip, tmp_path):
    user = tmp_path / "blender_user"
    user.mkdir()
    script = tmp_path / "install_and_render.py"
    script.write_text(INSTALL_SCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    env["BLENDER_USER_RESOURCES"] = str(user)
    out = tmp_path / "render.exr"
    try:
        args = [extension_zip, str(user), str(out), os.path.join(ROOT, "tools")]
        r = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=180,
                           cwd=str(tmp_path), env=env)
    except subprocess.TimeoutExpired as e:
        so = e.stdout.decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
        pytest.fail(f"install/render subprocess did not finish in 180 s; stdout tail: {so[-1500:]!r}")
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"no JSON result (rc={r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    res = json.loads(lines[-1])
    assert res["ok"], res.get("error")
    assert r.returncode == 0, r.stderr[-2000:]
    assert res["install"] == ["FINISHED"], res
    assert "VXPG" in res["engines"], res["engines"]
    assert "bl_ext.user_default.vxpg" in res["addons"], res["addons"]
    ext_site = os.path.realpath(str(user / "extensions"))
    assert res["vxpg_core"].startswith(ext_site + os.sep), \
        f"vxpg_core was imported from {res['vxpg_core']}, not from the extension's site-packages under {ext_site}"
    assert res["final_render_modules"] == ["bl_ext.user_default.vxpg.addon.final_render"], res
    assert res["stats"] == [{"spp": 2, "resolution": [24, 24], "cancelled": False}], res["stats"]
    assert out.is_file()
    assert res["finite"] and res["mean"] > 1e-3, f"the installed extension rendered black: {res['mean']}"
    assert res["disable"] == ["FINISHED"], res
    assert "VXPG" not in res["engines_after_disable"], "disabling the extension left the engine registered"
    assert not res["scene_vxpg_after_disable"], "disabling the extension left scene.vxpg registered"


def readme_install_commands():
    """The shell lines of the README's "Install in Blender" code block."""
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        text = f.read()
    section = text.split("## Install in Blender", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [ln.split("#", 1)[0].strip() for ln in block.splitlines() if ln.strip()]


def test_readme_make_extension_command():
    """The README's own `make extension` line, run as a user would, writes the zip it names."""
    lines = readme_install_commands()
    make_lines = [ln for ln in lines if ln.startswith("make extension")]
    assert make_lines, f"the README's install block has no `make extension` line: {lines}"
    m = manifest()
    zip_path = os.path.join(ROOT, "dist", f"{m['id']}-{m['version']}.zip")
    assert any(zip_path.endswith(os.path.normpath(tok)) for ln in lines for tok in shlex.split(ln)
               if tok.endswith(".zip")), f"the README installs a zip other than {zip_path}: {lines}"
    if os.path.exists(zip_path):
        os.remove(zip_path)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MAKEFLAGS", "MFLAGS")}
    r = subprocess.run(["bash", "-c", make_lines[0]], cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env=env)
    assert r.returncode == 0, f"`{make_lines[0]}` failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    assert os.path.isfile(zip_path), f"`{make_lines[0]}` did not write {zip_path}:\n{r.stdout[-1500:]}"
    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
    assert "blender_manifest.toml" in names and all(w.replace(os.sep, "/") in names for w in manifest_wheels())


def test_ext_cli_helper_reports_missing_cli(monkeypatch, capsys):
    """Where bpy ships no extension CLI the helper says so (exit 2) instead of a Python traceback."""
    monkeypatch.setattr(blender_ext_cli_module, "REL", os.path.join("no", "such", "blender_ext.py"))
    assert blender_ext_cli_module.main(["build"]) == 2
    assert "was not found" in capsys.readouterr().err
