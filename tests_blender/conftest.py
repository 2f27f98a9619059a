"""Fixtures for the real-Blender tests (`make test-blender`): Debian's Blender 4.3 in a chroot
(tools/blender_chroot.sh), the extension zip installed with Blender's own CLI into a fresh user
directory, and a scratch directory mounted at /scratch inside the chroot."""
import os
import shutil
import subprocess
import tomllib

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CHROOT = os.path.join(ROOT, "tools", "blender_chroot.sh")
with open(os.path.join(ROOT, "blender_manifest.toml"), "rb") as _f:
    _MANIFEST = tomllib.load(_f)
ZIP_NAME = f"{_MANIFEST['id']}-{_MANIFEST['version']}.zip"  # what `make extension` writes to dist/
ZIP = os.path.join(ROOT, "dist", ZIP_NAME)
ARTIFACTS = os.path.join(ROOT, "build", "test-blender")  # screenshots and logs are kept here


class RealBlender:
    """Runs commands in the chroot with /scratch = self.scratch and the extension's user dir."""

    def __init__(self, scratch):
        self.scratch = scratch
        self.user = "/scratch/user"

    def run(self, args, timeout=300):
        env = dict(os.environ, VXPG_SCRATCH=self.scratch, BLENDER_USER_RESOURCES=self.user)
        env.pop("DISPLAY", None)
        return subprocess.run([CHROOT, "run", *args], capture_output=True, text=True, timeout=timeout, env=env)

    def host(self, chroot_path):
        """/scratch/... inside the chroot -> the host path."""
        assert chroot_path.startswith("/scratch/")
        return os.path.join(self.scratch, chroot_path[len("/scratch/"):])


@pytest.fixture(scope="session")
def chroot():
    r = subprocess.run([CHROOT, "ensure"], capture_output=True, text=True, timeout=1500)
    if r.returncode == 3:  # the only skip: this machine cannot build or enter the chroot at all
        pytest.skip("real-Blender tests skipped: " + r.stderr.strip().splitlines()[-1])
    assert r.returncode == 0, f"tools/blender_chroot.sh ensure failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"


@pytest.fixture(scope="session")
def blender(chroot):
    """A real Blender with the extension installed by the README's command."""
    assert os.path.isfile(ZIP), f"{ZIP} is missing: `make test-blender` builds it with `make extension`"
    if os.path.isdir(ARTIFACTS):
        shutil.rmtree(ARTIFACTS)
    os.makedirs(ARTIFACTS)
    b = RealBlender(ARTIFACTS)
    # The README's install line, with the chroot's view of the zip.
    r = b.run(["blender", "--command", "extension", "install-file", "-r", "user_default", "-e",
               f"/vxpg/dist/{ZIP_NAME}"], timeout=300)
    assert r.returncode == 0 and 'Installed "vxpg"' in r.stdout, f"install failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    return b
