"""VXPG native core (Embree 4 path tracer).

The import runs an Embree ABI self-check: inside Blender, Blender's own Embree serves our
symbols, so a layout mismatch must refuse to load instead of corrupting memory.
"""
from . import _core
from ._core import (CancelFlag, Cancelled, GuideCache, InteractiveRenderer, Renderer, Scene, available_memory,
                    bsdf_eval, bsdf_sample, graph_modes, process_cpu_seconds)

_check = _core.abi_selfcheck()
if not _check["ok"]:
    raise ImportError(f"VXPG: Embree ABI mismatch, refusing to load: {_check}")


def runtime_info():
    """Embree runtime/header versions, the library file serving rtc* symbols, packet width."""
    return dict(_check)


__all__ = ["CancelFlag", "Cancelled", "Scene", "Renderer", "InteractiveRenderer", "GuideCache", "bsdf_sample", "bsdf_eval", "available_memory", "graph_modes",
           "process_cpu_seconds", "runtime_info"]
