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

    def set(self) -> None: ...

    def is_set(self) -> bool: ...

def abi_selfcheck() -> dict: ...

def process_cpu_seconds() -> float: ...

class Scene:
    def __init__(self) -> None: ...

    def set_dynamic(self, arg: bool, /) -> None: ...

    @property
    def use_light_tree(self) -> bool:
        """
        Pick finite lights by the light tree (True) or by power alone; set before commit()
        """

    @use_light_tree.setter
    def use_light_tree(self, arg: bool, /) -> None: ...

    @property
    def light_tree_depth(self) -> int: ...

    @property
    def light_tree_nodes(self) -> int: ...

    @property
    def dynamic(self) -> bool: ...

    def add_mesh(self, positions: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], triangles: Annotated[NDArray[numpy.uint32], dict(order='C', device='cpu', writable=False)], normals: object | None = None, corner_normals: object | None = None, uvs: object | None = None, material_slots: object | None = None, uv_layers: object | None = None, tangents: object | None = None, texspace: object | None = None) -> int: ...

    def replace_mesh(self, mesh: int, positions: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], triangles: Annotated[NDArray[numpy.uint32], dict(order='C', device='cpu', writable=False)], normals: object | None = None, corner_normals: object | None = None, uvs: object | None = None, material_slots: object | None = None, uv_layers: object | None = None, tangents: object | None = None, texspace: object | None = None) -> None: ...

    def add_image(self, pixels: Annotated[NDArray, dict(order='C', device='cpu')], lut: Sequence[float] = [], quantize: bool = False, srgb_encoded: bool = False) -> int: ...

    def set_image(self, id: int, pixels: Annotated[NDArray, dict(order='C', device='cpu')], lut: Sequence[float] = [], quantize: bool = False, srgb_encoded: bool = False) -> None: ...

    def load_images(self, ids: Sequence[int], sources: list, luts: Sequence[Sequence[float]], opaque: Sequence[bool], srgb_encoded: Sequence[bool], threads: int = 0, max_texel_bytes: float = -1.0, max_in_flight_bytes: float = 0.0) -> list:
        """
        Decode image files (str) or file bytes (bytes) in parallel into the given image slots. Returns,
        per entry, None (loaded) or (error, refused): refused = over max_texel_bytes (all images of this
        call together, < 0 = no limit) or the largest size, so not to be retried through Blender.
        max_in_flight_bytes (0 = a quarter of the machine's memory) bounds the decodes run at once.
        """

    @property
    def num_images(self) -> int: ...

    def image_texels(self, arg: int, /) -> NDArray[numpy.uint8]: ...

    @property
    def image_bytes(self) -> int: ...

    def remove_mesh(self, arg: int, /) -> None: ...

    def clear_instances(self) -> None: ...

    def clear_lights(self) -> None: ...

    def set_material(self, arg0: int, arg1: dict, /) -> None: ...

    @property
    def geometry_version(self) -> int: ...

    @property
    def num_meshes(self) -> int: ...

    @property
    def num_instances(self) -> int: ...

    def add_instance(self, mesh: int, transform: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], materials: Sequence[int], object_index: int = 0) -> int: ...

    def add_instances(self, mesh: int, transforms: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], materials: Sequence[int], object_index: Annotated[NDArray[numpy.int32], dict(order='C', device='cpu', writable=False)], motion: object | None = None) -> None: ...

    @property
    def has_motion(self) -> bool: ...

    def add_material(self, arg: dict, /) -> int: ...

    def add_light(self, arg: dict, /) -> None: ...

    def set_world(self, arg: Sequence[float], /) -> None: ...

    def set_world_texture(self, pixels: Annotated[NDArray[numpy.float32], dict(order='C', device='cpu', writable=False)], rotation: Sequence[Sequence[float]], strength: float, interpolation: str = 'Linear', srgb_encoded: bool = False) -> None: ...

    @property
    def has_world_texture(self) -> bool: ...

    def set_camera(self, arg: dict, /) -> None: ...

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
    def num_triangles(self) -> int: ...

    @property
    def num_lights(self) -> int: ...

    @property
    def bad_vertices(self) -> int: ...

    @property
    def bad_triangles(self) -> int: ...

    @property
    def build_seconds(self) -> float: ...

    @property
    def bounds(self) -> list[float]: ...

    def sample_lights(self, p: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], n: Sequence[float] = []) -> dict: ...

    def light_selection_pmf(self, p: Sequence[float], n: Sequence[float] = []) -> NDArray[numpy.float32]: ...

    def light_pdf(self, p: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], n: Sequence[float] = []) -> NDArray[numpy.float32]: ...

    def world_emitted(self, arg: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> NDArray[numpy.float32]: ...

    @property
    def world_light_pmf(self) -> float: ...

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

    def render(self, samples: int, time_limit: float = 0.0, threads: int = 0, progress: object | None = None) -> dict: ...

    def cancel(self) -> None: ...

    @property
    def samples_done(self) -> int: ...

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

    def passes(self) -> dict: ...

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
    def guiding(self) -> bool: ...

    def guide_stats(self) -> dict: ...

    def guide_rebuild(self) -> None: ...

    def guide_dump(self) -> dict: ...

    def guide_sample(self, arg0: int, arg1: Sequence[float], arg2: Annotated[NDArray[numpy.float32], dict(shape=(None, 5), order='C', device='cpu', writable=False)], /) -> dict: ...

    def guide_pdf(self, arg0: int, arg1: Sequence[float], arg2: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> NDArray[numpy.float32]: ...

    def path_guide_sample(self, x: Sequence[float], n: Sequence[float], u: Annotated[NDArray[numpy.float32], dict(shape=(None, 6), order='C', device='cpu', writable=False)], mixture: bool = False, superpixel: int = -1) -> dict: ...

    def path_guide_pdf(self, x: Sequence[float], n: Sequence[float], wi: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], mixture: bool = False, superpixel: int = -1) -> NDArray[numpy.float32]: ...

    def guide_superpixel(self, arg0: int, arg1: float, /) -> int: ...

class InteractiveRenderer:
    def __init__(self, threads: int = 0) -> None: ...

    def start(self, scene: Scene, settings: dict, camera: dict, preview_pixel_size: int = 4, max_samples: int = 0, aux: bool = False) -> int:
        """
        Start a progressive job (stopping the current one); aux: publish albedo and normal for the denoiser with every full-resolution image. Returns the job id.
        """

    def stop(self) -> None: ...

    def set_paused(self, arg: bool, /) -> None: ...

    @property
    def paused(self) -> bool: ...

    def frame(self, since: int = 0) -> object: ...

    def status(self) -> dict: ...

def box_solid_angle(arg0: Sequence[float], arg1: Sequence[float], arg2: Sequence[float], /) -> tuple[float, int]: ...

def box_sample(arg0: Sequence[float], arg1: Sequence[float], arg2: Sequence[float], arg3: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> dict: ...

def box_pdf(arg0: Sequence[float], arg1: Sequence[float], arg2: Sequence[float], arg3: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> NDArray[numpy.float32]: ...

def mis_weight(arg0: float, arg1: float, arg2: bool, /) -> float: ...

def default_settings() -> dict:
    """
    The render settings dict's keys with the defaults the core uses for absent keys (the add-on's property defaults are tested against these).
    """

def path_samples(seed: int, pixel: int, n: int, dims: int, pattern: str = 'SOBOL_BURLEY') -> NDArray[numpy.float32]: ...

def bsdf_sample(arg0: dict, arg1: Sequence[float], arg2: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> dict: ...

def bsdf_eval(arg0: dict, arg1: Sequence[float], arg2: Annotated[NDArray[numpy.float32], dict(shape=(None, 3), order='C', device='cpu', writable=False)], /) -> dict: ...
