"""Intel Open Image Denoise through its C API, from the library Blender itself ships.

Every Blender (official builds' `lib/`, the PyPI `bpy` wheel's `bpy/lib/`) carries
`libOpenImageDenoise.so.2` for Cycles, the way it carries Embree. Linking against it at build
time would need headers that no Debian package provides, and bundling the PyPI `pyoidn` wheel
would add 87 MB to a 28 MB extension, so the dozen C functions used here are declared with
ctypes and resolved at run time. ctypes drops the GIL during each call, so a denoise on a worker
thread never stalls Blender's UI. When the library cannot be found or fails, `DenoiseError`
carries a message for the user and the caller keeps the noisy image.

The filter is OIDN's "RT" (ray-traced images), `hdr` on, as Cycles uses it. Input passes and
prefiltering follow Cycles' settings of the same names:
- prefilter NONE: the albedo/normal are trusted as clean (`cleanAux`);
- FAST: OIDN denoises colour and noisy auxiliaries together;
- ACCURATE: albedo and normal are first denoised on their own, then used as clean auxiliaries.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Mapping

    import numpy.typing as npt

_FORMAT_FLOAT3 = 3
_DEVICE_CPU = 1
_QUALITY = {'HIGH': 6, 'BALANCED': 5, 'FAST': 4}  # OIDNQuality
ENV_LIBRARY = "VXPG_OIDN_LIBRARY"  # an explicit library path (tests, unusual installs)


class DenoiseError(RuntimeError):
    """Denoising could not run; the message says why, for Blender's report."""


def _library_names() -> list[str]:
    if sys.platform == "win32":
        return ["OpenImageDenoise.dll"]
    if sys.platform == "darwin":
        return ["libOpenImageDenoise.2.dylib", "libOpenImageDenoise.dylib"]
    return ["libOpenImageDenoise.so.2", "libOpenImageDenoise.so"]


def _blender_lib_dirs() -> list[str]:
    """Blender's own library folders: <install>/lib beside the version folder (official builds
    and the bpy wheel) and the binary's folder."""
    dirs = []
    try:
        import bpy
        local = bpy.utils.resource_path('LOCAL')
        if local:
            dirs.append(os.path.join(os.path.dirname(local), "lib"))
        if bpy.app.binary_path:
            dirs.append(os.path.join(os.path.dirname(bpy.app.binary_path), "lib"))
            dirs.append(os.path.dirname(bpy.app.binary_path))
    except Exception:  # outside Blender (tools): only the explicit path and the loader's search
        pass
    return dirs


def candidate_paths() -> list[str]:
    """Where the library is looked for, in order; VXPG_OIDN_LIBRARY, when set, is the only one."""
    explicit = os.environ.get(ENV_LIBRARY)
    if explicit:
        return [explicit]
    paths = [os.path.join(d, n) for d in _blender_lib_dirs() for n in _library_names()]
    paths += _library_names()  # the dynamic loader's search (already loaded, LD_LIBRARY_PATH)
    found = ctypes.util.find_library("OpenImageDenoise")
    if found:
        paths.append(found)
    return paths


def _declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    c_void_p, c_char_p, c_size_t = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t
    sigs = {
        "oidnNewDevice": (c_void_p, [ctypes.c_int]),
        "oidnSetDeviceInt": (None, [c_void_p, c_char_p, ctypes.c_int]),
        "oidnCommitDevice": (None, [c_void_p]),
        "oidnGetDeviceError": (ctypes.c_int, [c_void_p, ctypes.POINTER(c_char_p)]),
        "oidnReleaseDevice": (None, [c_void_p]),
        "oidnNewFilter": (c_void_p, [c_void_p, c_char_p]),
        "oidnSetSharedFilterImage": (None, [c_void_p, c_char_p, c_void_p, ctypes.c_int, c_size_t, c_size_t,
                                            c_size_t, c_size_t, c_size_t]),
        "oidnSetFilterBool": (None, [c_void_p, c_char_p, ctypes.c_bool]),
        "oidnSetFilterInt": (None, [c_void_p, c_char_p, ctypes.c_int]),
        "oidnCommitFilter": (None, [c_void_p]),
        "oidnExecuteFilter": (None, [c_void_p]),
        "oidnReleaseFilter": (None, [c_void_p]),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)  # AttributeError: not an OIDN 2 library
        fn.restype, fn.argtypes = res, args
    return lib


class _Oidn:
    """One loaded library and one CPU device per thread count; calls are serialised (one denoise
    at a time uses every core anyway)."""

    def __init__(self, lib: ctypes.CDLL, path: str) -> None:
        self.lib, self.path = lib, path
        self._devices: dict[int, int] = {}  # thread count -> OIDNDevice handle
        self.lock = threading.Lock()

    def device(self, threads: int) -> int:
        dev = self._devices.get(threads)
        if dev is None:
            dev = self.lib.oidnNewDevice(_DEVICE_CPU)
            if not dev:
                raise DenoiseError("Open Image Denoise could not create a CPU device")
            if threads > 0:
                self.lib.oidnSetDeviceInt(dev, b"numThreads", int(threads))
            self.lib.oidnCommitDevice(dev)
            self.check(dev)
            self._devices[threads] = dev
        return dev

    def check(self, dev: int) -> None:
        msg = ctypes.c_char_p()
        code = self.lib.oidnGetDeviceError(dev, ctypes.byref(msg))
        if code != 0:
            text = msg.value.decode(errors="replace") if msg.value else f"error {code}"
            raise DenoiseError(f"Open Image Denoise failed: {text}")


_loaded: _Oidn | None = None
_load_lock = threading.Lock()


def load() -> _Oidn:
    """The OIDN library (loaded once per process); DenoiseError names where it was looked for."""
    global _loaded
    with _load_lock:
        if _loaded is not None:
            return _loaded
        tried = []
        for path in candidate_paths():
            try:
                _loaded = _Oidn(_declare(ctypes.CDLL(path)), path)
                return _loaded
            except (OSError, AttributeError) as e:
                tried.append(f"{path} ({str(e).splitlines()[0][:120]})")
        raise DenoiseError("Open Image Denoise library not found, image left noisy. Looked in: " +
                           "; ".join(tried))


def _f3(a: npt.ArrayLike, h: int, w: int) -> np.ndarray:
    a = np.ascontiguousarray(np.asarray(a, dtype=np.float32)[..., :3])
    if a.shape != (h, w, 3):
        raise DenoiseError(f"denoise input has shape {a.shape}, expected {(h, w, 3)}")
    return a


def _run_filter(oidn: _Oidn, dev: int, images: dict[str, np.ndarray], output: np.ndarray, h: int, w: int,
                flags: dict[str, bool], quality: str) -> None:
    lib = oidn.lib
    filt = lib.oidnNewFilter(dev, b"RT")
    if not filt:
        oidn.check(dev)
        raise DenoiseError("Open Image Denoise has no RT filter")
    try:
        for name, arr in list(images.items()) + [("output", output)]:
            lib.oidnSetSharedFilterImage(filt, name.encode(), arr.ctypes.data, _FORMAT_FLOAT3, w, h, 0, 0, 0)
        for name, value in flags.items():
            lib.oidnSetFilterBool(filt, name.encode(), value)
        if quality in _QUALITY:
            lib.oidnSetFilterInt(filt, b"quality", _QUALITY[quality])
        lib.oidnCommitFilter(filt)
        oidn.check(dev)
        lib.oidnExecuteFilter(filt)
        oidn.check(dev)
    finally:
        lib.oidnReleaseFilter(filt)


def denoise(color: npt.ArrayLike, albedo: npt.ArrayLike | None = None, normal: npt.ArrayLike | None = None,
            prefilter: str = 'ACCURATE', quality: str = 'HIGH', threads: int = 0) -> np.ndarray:
    """Denoise an (h, w, 3|4) float image; returns a new float32 array of the same shape (alpha,
    if any, copied unchanged). `albedo`/`normal` (h, w, 3) are optional guides (normal needs
    albedo, as in OIDN). Raises DenoiseError; never returns a partly written image."""
    color = np.asarray(color, dtype=np.float32)
    h, w = color.shape[:2]
    if h == 0 or w == 0:
        return color.copy()
    oidn = load()
    rgb = _f3(color, h, w)
    # Non-finite input would spread over the filter's footprint; the film has none, but be safe.
    if not np.isfinite(rgb).all():
        rgb = np.nan_to_num(rgb, nan=0.0, posinf=0.0, neginf=0.0)
    aux = {}
    if albedo is not None:
        aux["albedo"] = _f3(albedo, h, w)
        if normal is not None:
            aux["normal"] = _f3(normal, h, w)
    out = np.empty_like(rgb)
    with oidn.lock:
        dev = oidn.device(int(threads))
        if prefilter == 'ACCURATE':
            for name in list(aux):
                clean = np.empty_like(aux[name])
                _run_filter(oidn, dev, {name: aux[name]}, clean, h, w, {}, quality)
                aux[name] = clean
        flags = {"hdr": True}
        if aux:
            flags["cleanAux"] = prefilter != 'FAST'
        _run_filter(oidn, dev, {"color": rgb, **aux}, out, h, w, flags, quality)
    if color.shape[2] == 4:
        return np.concatenate([out, color[..., 3:4]], axis=2)
    return out


def denoise_passes(native_passes: Mapping[str, np.ndarray | None], input_passes: str, prefilter: str,
                   quality: str = 'HIGH', threads: int = 0) -> np.ndarray:
    """Denoised Combined (h, w, 4) from a native pass dict, with the guides `input_passes`
    ('RGB' | 'RGB_ALBEDO' | 'RGB_ALBEDO_NORMAL', Cycles' names) from its denoising data."""
    albedo = native_passes["Denoising Albedo"] if input_passes != 'RGB' else None
    normal = native_passes["Denoising Normal"] if input_passes == 'RGB_ALBEDO_NORMAL' else None
    return denoise(native_passes["Combined"], albedo, normal, prefilter, quality, threads)
