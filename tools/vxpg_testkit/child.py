"""A fresh Python process with bpy and the add-on from this checkout, for measurements that need
their own process: their own peak RSS, a resource limit, or code that may hang or crash. The child
has tests/ and the checkout on sys.path, so its code can import helpers and addon.
"""
import os
import subprocess
import sys
import textwrap

from . import ROOT

_CHILD_PRELUDE = f"""import sys
sys.path.insert(0, {os.path.join(ROOT, 'tests')!r}); sys.path.insert(0, {ROOT!r})
import bpy, addon
addon.register()
"""


def run_child(code, timeout=300, blender=True):
    """Run `code` (dedented) in a fresh Python, after importing bpy and registering the add-on
    when `blender`; returns the fields after "RESULT" of the line it prints, failing with its
    output when there is none."""
    src = textwrap.dedent(code)
    if blender:
        src = _CHILD_PRELUDE + src + "\naddon.unregister()\n"
    r = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT")), None)
    assert line is not None and r.returncode == 0, f"rc {r.returncode}\n" + r.stdout[-2000:] + r.stderr[-3000:]
    return line.split()[1:]
