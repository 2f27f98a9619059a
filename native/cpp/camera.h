// Camera rays from Blender's own projection matrix (calc_matrix_camera), so sensor fit,
// shift and orthographic scale match Blender exactly without re-deriving them.
#pragma once
#include "math.h"

namespace vxpg {

struct Camera {
  Xform cam_to_world;   // Blender camera matrix_world (camera looks down its local -Z)
  float inv_proj[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // row-major inverse projection
  bool ortho = false;
  float clip_start = 1e-4f, clip_end = 1e30f;
  int width = 1, height = 1;

  Vec3 position() const { return cam_to_world.point(Vec3(0, 0, 0)); }
  Vec3 forward() const { return normalize(cam_to_world.vector(Vec3(0, 0, -1))); }

  // (fx, fy) in pixels, y up (row 0 = bottom, Blender's convention).
  void generate_ray(float fx, float fy, Vec3* o, Vec3* d, float* tmin, float* tmax) const {
    float nx = 2 * fx / width - 1, ny = 2 * fy / height - 1;
    auto unproject = [&](float z) {
      const float* m = inv_proj;
      float x = m[0] * nx + m[1] * ny + m[2] * z + m[3];
      float y = m[4] * nx + m[5] * ny + m[6] * z + m[7];
      float zz = m[8] * nx + m[9] * ny + m[10] * z + m[11];
      float w = m[12] * nx + m[13] * ny + m[14] * z + m[15];
      return Vec3(x / w, y / w, zz / w);
    };
    if (ortho) {
      Vec3 pn = unproject(-1);
      Vec3 local(pn.x, pn.y, 0);
      *o = cam_to_world.point(local);
      *d = normalize(cam_to_world.vector(Vec3(0, 0, -1)));
      *tmin = clip_start;
      *tmax = clip_end;
    } else {
      Vec3 pn = unproject(-1);
      Vec3 dl = normalize(pn);
      *o = cam_to_world.point(Vec3(0, 0, 0));
      Vec3 dw = cam_to_world.vector(dl);
      float s = length(dw);
      *d = dw / s;
      // clip distances are along the view axis; convert to distance along this ray.
      float cz = std::max(1e-6f, -dl.z);
      *tmin = clip_start / cz * s;
      *tmax = clip_end / cz * s;
    }
  }
};

}  // namespace vxpg
