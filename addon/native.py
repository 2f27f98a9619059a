"""Locate the native core. Inside Blender it comes from the extension's bundled wheel; in
development and tests from the virtual environment the Makefile builds."""
from __future__ import annotations

from types import ModuleType

_core: ModuleType | None = None


def core() -> ModuleType:
    """Return the vxpg_core module or raise RuntimeError with an actionable message."""
    global _core
    if _core is not None:
        return _core
    try:
        import vxpg_core
    except ImportError as e:  # missing wheel or Embree ABI mismatch (self-check)
        raise RuntimeError(
            f"VXPG native core could not be loaded ({e}). Reinstall the extension zip built for "
            "this Blender version (it bundles the cp311/cp313 wheels).") from e
    _core = vxpg_core
    return _core
