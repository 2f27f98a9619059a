"""Scene camera -> Blender's own projection matrix (sensor fit, shift, ortho scale included)."""
import numpy as np


def export_camera(scn, depsgraph, width, height, report):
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
    scn.set_camera(d)
    return {"position": list(m.translation), "forward": list(-np.array(m.col[2].xyz)), "ortho": ortho}
