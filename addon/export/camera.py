"""Scene camera -> Blender's own projection matrix (sensor fit, shift, ortho scale included)."""
import numpy as np


def export_camera(scn, depsgraph, width, height, report):
    d = camera_dict(depsgraph, width, height, report)
    scn.set_camera(d)
    m = np.array(d["cam_to_world"])
    return {"position": list(m[:3, 3]), "forward": list(-m[:3, 2]), "ortho": d["ortho"]}


def camera_dict(depsgraph, width, height, report):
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
    if data.type == 'PANO':
        report.warn("pano", "VXPG: panoramic cameras are not supported yet; rendering as perspective")
    m = cam_eval.matrix_world.normalized()
    d = {"cam_to_world": [list(row) for row in m], "inv_proj": [list(row) for row in proj.inverted()],
         "ortho": ortho, "clip_start": float(data.clip_start), "clip_end": float(data.clip_end),
         "width": int(width), "height": int(height)}
    return d


def region_camera_dict(region, rv3d, space):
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
            "ortho": ortho, "clip_start": clip_start, "clip_end": clip_end, "width": width, "height": height}

