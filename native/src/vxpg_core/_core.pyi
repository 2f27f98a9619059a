"""VXPG native core: Embree path tracer"""

from collections.abc import Sequence
from typing import Annotated

import numpy
from numpy.typing import NDArray


class Cancelled(Exception):
    pass

class CancelFlag:
    """
    Set from any thread (e.g. a watcher polling Blender's Esc) to stop Scene.commit and Renderer(...) set-up early; they then raise Cancelled. Once set it stays set (the phases read it more than once), so a new render takes a new flag.
    """

    def __init__(self) -> None: ...

    def set(self) -> None:
        """Ask the running commit or set-up to stop (safe from any thread)."""

    def is_set(self) -> bool:
        """Whether set() was called."""

def abi_selfcheck() -> dict:
    """
    Check the Embree library loaded at run time against the headers the core was built with (versions, a test hit, a struct-layout canary, packet support); a dict with 'ok' and the details.
    """

def available_memory() -> int:
    """
    Bytes this process may still allocate: the kernel's MemAvailable, or what is left under an address-space limit (ulimit -v, RLIMIT_AS) if that is less. The basis of every automatic memory limit (film guard, texture limit, decode budget).
    """

def process_cpu_seconds() -> float:
    """
    CPU seconds this process has used, user + system, all threads (the benchmarks' time base).
    """

class Scene:
    def __init__(self) -> None: ...

    def set_dynamic(self, arg: bool, /) -> None:
        """
        Mark the scene as edited between renders (viewport, persistent data): meshes, instances and lights may then be replaced and commit() rebuilds only what changed. Set before adding geometry.
        """

    @property
    def use_light_tree(self) -> bool:
        """
        Pick finite lights by the light tree (True) or by power alone; set before commit()
        """

    @use_light_tree.setter
    def use_light_tree(self, arg: bool, /) -> None: ...

    @property
    def light_tree_depth(self) -> int:
        """Depth of the light tree built by commit() (0 without finite lights)."""

    @property
    def light_tree_nodes(self) -> int:
        """Nodes of the light tree built by commit()."""

    @property
    def dynamic(self) -> bool:
        """Whether set_dynamic(True) was called."""

    def add_mesh(self, positions: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], triangles: Annotated[NDArray[numpy.uint32], dict(order='C', device='cpu', writable=False)], normals: object | None = None, corner_normals: object | None = None, uvs: object | None = None, material_slots: object | None = None, uv_layers: object | None = None, tangents: object | None = None, texspace: object | None = None) -> int:
        """
        Add a triangle mesh in object space; returns its id. positions (n, 3) float32, triangles (m, 3) uint32; optional per-vertex normals, per-corner normals and uvs (float32, three corners per triangle), per-triangle material slots (int32), named UV layers, tangents and the texture-space box. Bad vertices and triangles (non-finite, out-of-range indices) are dropped and counted.
        """

    def replace_mesh(self, mesh: int, positions: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], triangles: Annotated[NDArray[numpy.uint32], dict(order='C', device='cpu', writable=False)], normals: object | None = None, corner_normals: object | None = None, uvs: object | None = None, material_slots: object | None = None, uv_layers: object | None = None, tangents: object | None = None, texspace: object | None = None) -> None:
        """
        Dynamic scenes: replace mesh `mesh`'s data (its instances keep referring to it); arguments as add_mesh.
        """

    def add_image(self, pixels: Annotated[NDArray, dict(order='C', device='cpu')], lut: Sequence[float] = [], quantize: bool = False, srgb_encoded: bool = False) -> int:
        """
        Add a texture from a (h, w, 4) uint8 or float32 array, rows bottom-up; returns its id.
        """

    def set_image(self, id: int, pixels: Annotated[NDArray, dict(order='C', device='cpu')], lut: Sequence[float] = [], quantize: bool = False, srgb_encoded: bool = False) -> None:
        """Replace texture `id` (same arguments as add_image)."""

    def load_images(self, ids: Sequence[int], sources: list, luts: Sequence[Sequence[float]], opaque: Sequence[bool], srgb_encoded: Sequence[bool], threads: int = 0, max_texel_bytes: float = -1.0, max_in_flight_bytes: float = 0.0) -> list:
        """
        Decode image files (str) or file bytes (bytes) in parallel into the given image slots. Returns,
        per entry, None (loaded) or (error, refused): refused = over max_texel_bytes (all images of this
        call together, < 0 = no limit) or the largest size, so not to be retried through Blender.
        max_in_flight_bytes (0 = a quarter of available_memory()) bounds the decodes run at once.
        """

    @property
    def num_images(self) -> int:
        """Number of texture slots."""

    def image_texels(self, arg: int, /) -> NDArray[numpy.uint8]:
        """Test hook: an 8-bit texture's texels, (h, w, 4) uint8."""

    @property
    def image_bytes(self) -> int:
        """Bytes the textures' texels hold."""

    def remove_mesh(self, arg: int, /) -> None:
        """Dynamic scenes: free mesh `id` (its instances must be cleared first)."""

    def clear_instances(self) -> None:
        """Dynamic scenes: drop every instance before re-adding them."""

    def clear_lights(self) -> None:
        """Dynamic scenes: drop every user light before re-adding them."""

    def set_material(self, id: int, material: dict) -> None:
        """Replace material `id` with a material dict (as add_material)."""

    @property
    def geometry_version(self) -> int:
        """
        Bumped whenever geometry or transforms change (guide caches key on it).
        """

    @property
    def num_meshes(self) -> int:
        """Number of meshes."""

    @property
    def num_instances(self) -> int:
        """Number of instances."""

    def add_instance(self, mesh: int, transform: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], materials: Sequence[int], object_index: int = 0) -> int:
        """
        Place mesh `mesh` with a 4x4 row-major object-to-world transform and its material ids per slot; returns the instance id. A non-finite transform is refused.
        """

    def add_instances(self, mesh: int, transforms: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], materials: Sequence[int], object_index: Annotated[NDArray[numpy.int32], dict(order='C', device='cpu', writable=False)], motion: object | None = None) -> None:
        """
        Place mesh `mesh` k times: transforms (k, 4, 4), one object index per transform, optional motion (k, steps, 4, 4) over the shutter.
        """

    @property
    def has_motion(self) -> bool:
        """Whether any instance moves over the shutter."""

    def add_material(self, arg: dict, /) -> int:
        """
        Add a material dict (front/back closures, optional shader graph); returns its id.
        """

    def add_light(self, arg: dict, /) -> None:
        """
        Add a light dict (type, transform, colour, strength and the type's size keys).
        """

    def set_world(self, arg: Sequence[float], /) -> None:
        """Constant world colour (linear RGB); replaces a world texture."""

    def set_world_texture(self, pixels: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], rotation: Sequence[Sequence[float]], strength: float, interpolation: str = 'Linear', srgb_encoded: bool = False) -> None:
        """
        HDRI world: pixels (h, w, 3|4) float32, rows bottom-up, linear; rotation 3x3 world-to-map (orthogonal); strength multiplies the texels. Replaces the constant colour.
        """

    @property
    def has_world_texture(self) -> bool:
        """Whether the world is an environment map."""

    def set_camera(self, arg: dict, /) -> None:
        """
        The render camera: a camera dict (resolution, matrices, projection, lens, shutter).
        """

    def commit(self, cancel: CancelFlag | None = None) -> None:
        """
        Build what changed (BVHs, lights). cancel: a CancelFlag; once set, the build stops and Cancelled is raised (the scene is then uncommitted).
        """

    @property
    def embree_bytes(self) -> int:
        """Bytes Embree holds for the BVHs."""

    @property
    def memory_bytes(self) -> int:
        """
        Bytes of the scene: meshes, instances, textures, lights and Embree's BVHs.
        """

    @property
    def num_triangles(self) -> int:
        """Triangles over all meshes (not instanced copies)."""

    @property
    def num_lights(self) -> int:
        """Lights after commit(), emissive triangles included."""

    @property
    def bad_vertices(self) -> int:
        """Vertices dropped as non-finite."""

    @property
    def bad_triangles(self) -> int:
        """Triangles dropped: out-of-range or bad-vertex indices, or degenerate."""

    @property
    def build_seconds(self) -> float:
        """Seconds the last commit() took."""

    @property
    def bounds(self) -> list[float]:
        """World bounds after commit(): [xmin, ymin, zmin, xmax, ymax, zmax]."""

    def sample_lights(self, p: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], n: Sequence[float] = []) -> dict:
        """
        Test hook: NEE light samples from point p for uniforms u (n, 3): dict of wi, pdf (selection pmf included), Le, dist, delta and the light picked; n: receiver normal (empty: none).
        """

    def light_selection_pmf(self, p: Sequence[float], n: Sequence[float] = []) -> NDArray[numpy.float32]:
        """
        Test hook: selection probability of every light from p (n: receiver normal, empty: none).
        """

    def light_pdf(self, p: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], n: Sequence[float] = []) -> NDArray[numpy.float32]:
        """
        Test hook: pdf with which NEE from p produces each direction wi (n, 3): the value MIS uses.
        """

    def world_emitted(self, arg: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> NDArray[numpy.float32]:
        """
        Test hook: radiance an escaped ray in each unit direction wi (n, 3) sees.
        """

    @property
    def world_light_pmf(self) -> float:
        """Test hook: selection probability of the world light (-1 without one)."""

class GuideCache:
    """
    The guide's voxel geometry of a dynamic scene, reused while its geometry is unchanged
    """

    def __init__(self) -> None: ...

    @property
    def hits(self) -> int:
        """renders that reused the geometry"""

    @property
    def builds(self) -> int:
        """renders that built it"""

class Renderer:
    def __init__(self, scene: Scene, settings: dict, threads: int = 0, window: object | None = None, cache: GuideCache | None = None, cancel: CancelFlag | None = None) -> None:
        """
        A final-render session of the scene's camera; window (x, y, width, height), pixels from the bottom left: render only that region of the frame (border render); cache: a GuideCache kept between renders of the same dynamic scene (persistent data) to reuse the guide's geometry; cancel: a CancelFlag that stops the guide's set-up (raising Cancelled) and later passes
        """

    def render(self, samples: int, time_limit: float = 0.0, threads: int = 0, progress: object | None = None) -> dict:
        """
        Render `samples` more samples per pixel (or until time_limit seconds, or until adaptive sampling converges) on `threads` threads (0: all); progress(done, total, fraction) is called from the calling thread and may return False to stop. Returns the statistics dict.
        """

    def cancel(self) -> None:
        """Stop render() at the next tile (safe from any thread)."""

    @property
    def samples_done(self) -> int:
        """Samples per pixel accumulated so far."""

    @property
    def converged(self) -> bool:
        """
        Adaptive sampling: every pixel reached the noise threshold (no more passes run)
        """

    @property
    def adaptive_min_samples(self) -> int:
        """
        Adaptive sampling: samples every pixel gets before convergence is checked (0: off)
        """

    def passes(self) -> dict:
        """
        The averaged passes by Blender name: (height, width, channels) float32, rows bottom-up.
        """

    @property
    def memory_bytes(self) -> int:
        """
        Bytes this render holds now: film, adaptive sampling, the guide and its records.
        """

    @staticmethod
    def bytes_per_pixel(arg: dict, /) -> int:
        """
        Native bytes per pixel a render with these settings allocates (the up-front memory guard).
        """

    @property
    def guiding(self) -> bool:
        """Whether this render has a guide."""

    def guide_stats(self) -> dict:
        """
        The guide's statistics (rebuilds, voxels, tables, acceptance, the adaptive trial's decision); empty without a guide.
        """

    def guide_rebuild(self) -> None:
        """Test hook: rebuild the guide from the records gathered so far."""

    def guide_dump(self) -> dict:
        """
        Debug: the guide's voxels (cell, boxes, importance, cluster), superpixel labels and tables.
        """

    def guide_sample(self, superpixel: int, x: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 5), order='C', device='cpu', writable=False)]) -> dict:
        """
        Test hook (paper estimator): directions from point x drawn by superpixel s's distribution (-1: the global tables) for uniforms u (n, 5): wi, pdf, ok, and whether the hit lies in the voxel aimed at.
        """

    def guide_pdf(self, superpixel: int, x: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)]) -> NDArray[numpy.float32]:
        """
        Test hook (paper estimator): the guide pdf of each direction wi from x.
        """

    def path_guide_sample(self, x: Sequence[float], n: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 6), order='C', device='cpu', writable=False)], mixture: bool = False, superpixel: int = -1) -> dict:
        """
        Test hook (PATH estimator): directions from vertex (x, n) drawn by its region table (mixture: or a white Lambert BSDF with the region's probability c) for uniforms u (n, 6).
        """

    def path_guide_pdf(self, x: Sequence[float], n: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], mixture: bool = False, superpixel: int = -1) -> NDArray[numpy.float32]:
        """
        Test hook (PATH estimator): the pdf path_guide_sample draws each direction wi with.
        """

    def guide_superpixel(self, pixel: int, u: float) -> int:
        """Test hook: the superpixel a path sample of `pixel` uses for uniform u."""

def box_solid_angle(lo: Sequence[float], hi: Sequence[float], x: Sequence[float]) -> tuple[float, int]:
    """
    Test hook: solid angle of box (lo, hi) seen from x and the number of faces facing x.
    """

def box_sample(lo: Sequence[float], hi: Sequence[float], x: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)]) -> dict:
    """
    Test hook: directions from x uniform in the box's solid angle for uniforms u (n, 3).
    """

def box_pdf(lo: Sequence[float], hi: Sequence[float], x: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)]) -> NDArray[numpy.float32]:
    """Test hook: the pdf box_sample draws each direction wi with."""

class InteractiveRenderer:
    def __init__(self, threads: int = 0) -> None: ...

    def start(self, scene: Scene, settings: dict, camera: dict, preview_pixel_size: int = 4, max_samples: int = 0, aux: bool = False) -> int:
        """
        Start a progressive job (stopping the current one); aux: publish albedo and normal for the denoiser with every full-resolution image. Returns the job id.
        """

    def stop(self) -> None:
        """Stop the running job and wait for its thread."""

    def set_paused(self, arg: bool, /) -> None:
        """
        Pause or resume the running job (the viewport while Blender plays back or is hidden).
        """

    @property
    def paused(self) -> bool:
        """Whether the job is paused."""

    def frame(self, since: int = 0) -> object:
        """
        The newest image published after version `since` (None if none yet): dict of pixels (h, w, 4), albedo/normal (with aux), samples, whether it is a preview, version and job.
        """

    def status(self) -> dict:
        """
        The job's state: id, version, samples, running/idle, timings, error text, guide-cache use.
        """

def mis_weight(a: float, b: float, balance: bool) -> float:
    """
    Test hook: the MIS weight of a technique with pdf a against b (power or balance heuristic).
    """

def path_samples(seed: int, pixel: int, n: int, dims: int, pattern: str = 'SOBOL_BURLEY') -> NDArray[numpy.float32]:
    """
    Test hook: the first `dims` numbers of samples 0..n-1 of a pixel, as a path draws them.
    """

def bsdf_sample(side: dict, wo: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)]) -> dict:
    """
    Test hook: samples of a material side's BSDF (local frame, z = normal) for uniforms u (n, 3): wi, weight (f cos / pdf), pdf, lobe flags, ok.
    """

def bsdf_eval(side: dict, wo: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)]) -> dict:
    """
    Test hook: f cos and pdf of a material side's BSDF for each wi (local frame).
    """

def graph_modes() -> dict:
    """
    The shader graph's op names and mode layouts: {'ops': {op: [field dicts (name, shift, bits, values)]}, 'enums': {name: [value names, in value order]}}; values names the enumeration a field indexes, None for an integer or a flag. The exporter packs modes from this table.
    """

def default_settings() -> dict:
    """
    The render settings dict's keys with the defaults the core uses for absent keys (the add-on's property defaults are tested against these).
    """
