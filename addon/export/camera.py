"""Scene camera -> Blender's own projection matrix (sensor fit, shift, ortho scale included), plus
Cycles' panoramic projections and thin-lens depth of field, set up as Cycles' blender/camera.cpp does."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import bpy
    import vxpg_core

    from . import ExportReport


def export_camera(scn: vxpg_core.Scene, depsgraph: bpy.types.Depsgraph, width: int, height: int,
                  report: ExportReport) -> dict[str, Any]:
    d = camera_dict(depsgraph, width, height, report)
    scn.set_camera(d)
    m = np.array(d["cam_to_world"])
    return {"position": list(m[:3, 3]), "forward": list(-m[:3, 2]), "ortho": d["ortho"]}


# Panoramic projections the native camera renders (Cycles' formulas); others fall back to perspective.
PANORAMAS = ("EQUIRECTANGULAR", "FISHEYE_EQUIDISTANT", "FISHEYE_EQUISOLID")


def camera_dict(depsgraph: bpy.types.Depsgraph, width: int, height: int, report: ExportReport) -> dict[str, Any]:
    """The scene camera as the native camera dict (final renders, and the viewport's camera view)."""
    scene = depsgraph.scene
    cam_obj = scene.camera
    if cam_obj is None:
        raise RuntimeError("The scene has no active camera")
    cam_eval = cam_obj.evaluated_get(depsgraph)
    r = scene.render
    proj = cam_eval.calc_matrix_camera(depsgraph, x=width, y=height,
                                       scale_x=r.pixel_aspect_x, scale_y=r.pixel_aspect_y)
    data = cam_eval.data
    ortho = data.type == 'ORTHO'
    m = cam_eval.matrix_world.normalized()
    d = {"cam_to_world": [list(row) for row in m], "inv_proj": [list(row) for row in proj.inverted()],
         "ortho": ortho, "clip_start": float(data.clip_start), "clip_end": float(data.clip_end),
         "width": int(width), "height": int(height)}
    if data.type == 'PANO':
        d.update(_panorama(data, scene, report))
    elif data.type not in ('PERSP', 'ORTHO'):
        report.warn("camera_type", f"VXPG: {data.type.lower()} cameras are not supported; rendering as perspective")
    if data.dof.use_dof:
        d.update(_depth_of_field(data, cam_eval, depsgraph, report))
    return d


def _panorama_type(data: bpy.types.Camera) -> str | None:
    # Blender 4.x+ keeps the panorama settings on the camera; older files had them in data.cycles.
    t = getattr(data, "panorama_type", None)
    if t is None:
        t = getattr(getattr(data, "cycles", None), "panorama_type", None)
    return t


def _panorama(data: bpy.types.Camera, scene: bpy.types.Scene, report: ExportReport) -> dict[str, Any]:
    """Panoramic projection keys, as Cycles' blender/camera.cpp sets them up for its kernel."""
    ptype = _panorama_type(data)
    if ptype not in PANORAMAS:
        report.warn("pano", f"VXPG: panoramic camera type {ptype} is not supported yet; rendering as perspective")
        return {}
    r = scene.render
    # Sensor fitted to the render's aspect like Cycles (used by the equisolid fisheye, in mm).
    xr = r.resolution_x * r.resolution_percentage / 100.0 * r.pixel_aspect_x
    yr = r.resolution_y * r.resolution_percentage / 100.0 * r.pixel_aspect_y
    fit = data.sensor_fit
    horizontal = fit == 'HORIZONTAL' or (fit == 'AUTO' and xr > yr)
    size = data.sensor_height if fit == 'VERTICAL' else data.sensor_width
    sw, sh = (size, size * yr / xr) if horizontal else (size * xr / yr, size)
    return {"panorama": ptype,
            "longitude_min": float(data.longitude_min), "longitude_max": float(data.longitude_max),
            "latitude_min": float(data.latitude_min), "latitude_max": float(data.latitude_max),
            "fisheye_fov": float(data.fisheye_fov), "fisheye_lens": float(data.fisheye_lens),
            "sensor_width": float(sw), "sensor_height": float(sh),
            "shift_x": float(data.shift_x), "shift_y": float(data.shift_y)}


def focus_distance(cam_obj: bpy.types.Object, data: bpy.types.Camera, depsgraph: bpy.types.Depsgraph) -> float:
    """Cycles' blender_camera_focal_distance: the focus object's (or bone's) distance along the
    camera's view axis, else the Distance setting."""
    dof = data.dof
    target = dof.focus_object
    if target is None:
        return float(dof.focus_distance)
    target = target.evaluated_get(depsgraph)
    tm = target.matrix_world
    if dof.focus_subtarget and target.pose is not None:
        bone = target.pose.bones.get(dof.focus_subtarget)
        if bone is not None:
            tm = tm @ bone.matrix
    cm = cam_obj.matrix_world.normalized()
    view_dir = cm.col[2].to_3d().normalized()
    return abs(view_dir.dot(cm.col[3].to_3d() - tm.col[3].to_3d()))


def _depth_of_field(data: bpy.types.Camera, cam_obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph,
                    report: ExportReport) -> dict[str, Any]:
    """Thin-lens keys with Cycles' aperture: radius lens[mm] * 1e-3 / (2 f-stop) in scene units
    (orthographic: 1 / (2 f-stop)), blades < 3 meaning a round aperture."""
    dof = data.dof
    fstop = max(float(dof.aperture_fstop), 1e-5)
    size = 1.0 / (2.0 * fstop) if data.type == 'ORTHO' else data.lens * 1e-3 / (2.0 * fstop)
    focal = focus_distance(cam_obj, data, depsgraph)
    if focal <= 0:
        report.warn("dof_focus", "VXPG: depth of field with a focus distance of 0 defocuses the whole image")
    return {"aperture_size": float(size), "focal_distance": float(focal),
            "aperture_blades": int(dof.aperture_blades) if dof.aperture_blades >= 3 else 0,
            "aperture_rotation": float(dof.aperture_rotation), "aperture_ratio": float(dof.aperture_ratio)}


def _camera_frame_in_region(region: bpy.types.Region, rv3d: bpy.types.RegionView3D, space: bpy.types.SpaceView3D,
                            scene: bpy.types.Scene) -> tuple[float, float, float, float] | None:
    """(xmin, ymin, xmax, ymax) of the scene camera's frame in region pixels (camera view)."""
    from bpy_extras.view3d_utils import location_3d_to_region_2d
    cam = space.camera
    mw = cam.matrix_world.normalized()
    pts = [location_3d_to_region_2d(region, rv3d, mw @ v) for v in cam.data.view_frame(scene=scene)]
    if any(p is None for p in pts):
        return None
    xs, ys = [p.x for p in pts], [p.y for p in pts]
    return min(xs), min(ys), max(xs), max(ys)


def region_window(region: bpy.types.Region, rv3d: bpy.types.RegionView3D, space: bpy.types.SpaceView3D,
                  scene: bpy.types.Scene) -> list[int] | None:
    """The viewport's render region as [x, y, w, h] in region pixels, or None for the whole view:
    looking through the camera, the scene's Render Region (Ctrl-B) inside the camera frame;
    otherwise the viewport's own render border (Ctrl-B in the 3D view), as Cycles uses them."""
    width, height = int(region.width), int(region.height)
    if rv3d.view_perspective == 'CAMERA' and space.camera is not None and space.camera.type == 'CAMERA':
        if not scene.render.use_border:
            return None
        frame = _camera_frame_in_region(region, rv3d, space, scene)
        if frame is None:
            return None
        fx0, fy0, fx1, fy1 = frame
        r = scene.render
        box = (fx0 + r.border_min_x * (fx1 - fx0), fy0 + r.border_min_y * (fy1 - fy0),
               fx0 + r.border_max_x * (fx1 - fx0), fy0 + r.border_max_y * (fy1 - fy0))
    elif getattr(space, "use_render_border", False):
        box = (space.render_border_min_x * width, space.render_border_min_y * height,
               space.render_border_max_x * width, space.render_border_max_y * height)
    else:
        return None
    x0, y0 = max(0, int(box[0])), max(0, int(box[1]))
    x1, y1 = min(width, int(box[2])), min(height, int(box[3]))
    if x1 <= x0 or y1 <= y0:
        return [0, 0, 0, 0]  # the region is outside the view: nothing to render
    if (x0, y0, x1, y1) == (0, 0, width, height):
        return None
    return [x0, y0, x1 - x0, y1 - y0]


def region_camera_dict(region: bpy.types.Region, rv3d: bpy.types.RegionView3D, space: bpy.types.SpaceView3D,
                       scene: bpy.types.Scene | None = None) -> dict[str, Any]:
    """A 3D viewport's view (any navigation, or looking through the camera) as a native camera dict:
    rays come from the region's own view and window matrices, so they match what Blender draws."""
    width, height = int(region.width), int(region.height)
    cam_to_world = rv3d.view_matrix.inverted()
    ortho = not rv3d.is_perspective
    clip_start, clip_end = float(space.clip_start), float(space.clip_end)
    if rv3d.view_perspective == 'CAMERA' and space.camera is not None and space.camera.type == 'CAMERA':
        clip_start, clip_end = float(space.camera.data.clip_start), float(space.camera.data.clip_end)
    elif ortho:
        # Blender's orthographic viewport clips at [-clip_end/2, clip_end/2] around the view
        # origin; start the rays that far back instead (the native camera starts at its plane).
        from mathutils import Matrix
        cam_to_world = cam_to_world @ Matrix.Translation((0.0, 0.0, clip_end * 0.5))
        clip_start = 0.0
    return {"cam_to_world": [list(row) for row in cam_to_world], "inv_proj": [list(row) for row in
                                                                           rv3d.window_matrix.inverted()],
            "ortho": ortho, "clip_start": clip_start, "clip_end": clip_end, "width": width, "height": height,
            "window": region_window(region, rv3d, space, scene) if scene is not None else None}

