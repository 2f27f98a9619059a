// Camera rays. Perspective and orthographic rays come from Blender's own projection matrix
// (calc_matrix_camera), so sensor fit, shift and orthographic scale match Blender exactly without
// re-deriving them. Panoramic projections, the thin lens (depth of field) and the clipping rules
// follow Cycles (intern/cycles/kernel/camera/camera.h and projection.h) so renders line up with it.
#pragma once
#include "math.h"
#include "ray.h"
#include "sampling.h"

namespace vxpg {

// Blender's panorama_type values we can render; the exporter falls back to perspective for others.
enum class Panorama : int { None = 0, Equirectangular = 1, FisheyeEquidistant = 2, FisheyeEquisolid = 3 };

struct Camera {
  Xform cam_to_world;  // Blender camera matrix_world, scale removed (camera looks down its local -Z)
  float inv_proj[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};  // row-major inverse projection
  bool ortho = false;
  float clip_start = 1e-4f, clip_end = 1e30f;
  int width = 1, height = 1;
  // Border render (render region): the camera renders pixels [window_x, window_x + width) x
  // [window_y, window_y + height) of a full_width x full_height frame; 0 = the window is the frame.
  int window_x = 0, window_y = 0, full_width = 0, full_height = 0;

  // Panoramic projection (replaces inv_proj when not None). Angles in radians, lengths in mm.
  Panorama panorama = Panorama::None;
  float longitude_min = -kPi, longitude_max = kPi, latitude_min = -0.5f * kPi, latitude_max = 0.5f * kPi;
  float fisheye_fov = kPi, fisheye_lens = 10.5f;
  float sensor_width = 36.0f, sensor_height = 24.0f;  // fitted to the render aspect like Cycles does
  float shift_x = 0, shift_y = 0;                     // panoramas: offset of the [0,1]^2 view plane

  // Thin lens. aperture_size is the lens radius in scene units (0: pinhole), focal_distance the
  // distance of the plane (panoramas: sphere) in focus; blades < 3 means a round aperture.
  float aperture_size = 0, focal_distance = 10;
  int blades = 0;
  float blades_rotation = 0, aperture_ratio = 1;

  bool has_dof() const { return aperture_size > 0; }
  int frame_width() const { return full_width > 0 ? full_width : width; }
  int frame_height() const { return full_height > 0 ? full_height : height; }
  // Restrict to the window (x, y, w, h) of the current frame, in pixels, y up.
  void set_window(int x, int y, int w, int h) {
    full_width = frame_width();
    full_height = frame_height();
    window_x += x;
    window_y += y;
    width = w;
    height = h;
  }
  // The same view with 1/n of the pixels per side (the viewport's navigation preview).
  Camera downscaled(int n) const {
    Camera c = *this;
    c.width = std::max(1, width / n);
    c.height = std::max(1, height / n);
    if (full_width > 0) {
      // Keep the window where it is in the frame: scale the frame by the window's own ratio.
      c.full_width = std::max(1, int(float(full_width) * c.width / width + 0.5f));
      c.full_height = std::max(1, int(float(full_height) * c.height / height + 0.5f));
      c.window_x = int(float(window_x) * c.width / width + 0.5f);
      c.window_y = int(float(window_y) * c.height / height + 0.5f);
    }
    return c;
  }
  Vec3 position() const { return cam_to_world.point(Vec3(0, 0, 0)); }
  Vec3 forward() const { return normalize(cam_to_world.vector(Vec3(0, 0, -1))); }

  // Ray through the lens centre for film position (fx, fy) in pixels, y up (row 0 = bottom,
  // Blender's convention). Returns false where the projection has no ray (outside a fisheye's
  // circle); the ray is then empty (tmax < tmin) so that an intersection finds nothing.
  bool generate_ray(float fx, float fy, Ray* r) const { return generate(fx, fy, nullptr, r); }
  // Same with a point on the lens from two uniform numbers (ignored without depth of field).
  bool generate_ray(float fx, float fy, Vec2 lens_u, Ray* r) const {
    return generate(fx, fy, has_dof() ? &lens_u : nullptr, r);
  }

  // Point on the lens in camera units (Cycles' camera_sample_aperture): uniform over the disk by the
  // concentric map or over the regular polygon, then squeezed in x for anamorphic bokeh.
  Vec2 sample_aperture(Vec2 u) const {
    Vec2 b =
        blades >= 3 ? sample_regular_polygon(float(blades), blades_rotation, u) : sample_uniform_disk_concentric(u);
    b.x /= aperture_ratio > 0 ? aperture_ratio : 1.0f;
    return {b.x * aperture_size, b.y * aperture_size};
  }

  // Cycles' regular_polygon_sample: a corner triangle chosen by u.x, uniform inside it; unit
  // circumradius, first corners at +-pi/n from the rotation angle.
  static Vec2 sample_regular_polygon(float corners, float rotation, Vec2 u) {
    float corner = std::floor(u.x * corners);
    float a = u.x * corners - corner, b = u.y;
    a = std::sqrt(a);
    b = b * a;
    a = 1.0f - a;
    float angle = kPi / corners;
    Vec2 p{(a + b) * std::cos(angle), (a - b) * std::sin(angle)};
    rotation += corner * 2.0f * angle;
    float cr = std::cos(rotation), sr = std::sin(rotation);
    return {cr * p.x - sr * p.y, sr * p.x + cr * p.y};
  }

  // Direction of a panoramic projection in Cycles' panorama camera frame (+X forward, +Z up) for
  // view-plane coordinates (u, v) in [0,1]^2; false outside the image circle of a fisheye.
  bool panorama_direction(float u, float v, Vec3* dir) const {
    switch (panorama) {
      case Panorama::Equirectangular: {
        // Cycles' equirectangular_range = (lon_min - lon_max, -lon_min, lat_min - lat_max, pi/2 - lat_min)
        float phi = (longitude_min - longitude_max) * u - longitude_min;
        float theta = (latitude_min - latitude_max) * v - latitude_min + 0.5f * kPi;
        float st = std::sin(theta);
        *dir = Vec3(st * std::cos(phi), st * std::sin(phi), std::cos(theta));
        return true;
      }
      case Panorama::FisheyeEquidistant: {
        // The circle fills the frame in normalised coordinates (an ellipse on non-square images).
        float x = (u - 0.5f) * 2.0f, y = (v - 0.5f) * 2.0f;
        float r = std::sqrt(x * x + y * y);
        if (r > 1.0f) return false;
        *dir = fisheye_direction(r * fisheye_fov * 0.5f, x, y, r);
        return true;
      }
      case Panorama::FisheyeEquisolid: {
        float x = (u - 0.5f) * sensor_width, y = (v - 0.5f) * sensor_height;  // mm on the sensor
        float rmax = 2.0f * fisheye_lens * std::sin(fisheye_fov * 0.25f);
        float r = std::sqrt(x * x + y * y);
        if (r > rmax) return false;
        *dir = fisheye_direction(2.0f * std::asin(r / (2.0f * fisheye_lens)), x, y, r);
        return true;
      }
      case Panorama::None: break;
    }
    return false;
  }

 private:
  // Cycles' fisheye_to_direction: angle theta from the axis, azimuth of the sensor point (x, y).
  static Vec3 fisheye_direction(float theta, float x, float y, float r) {
    float cphi = r > 0 ? clampf(x / r, -1.0f, 1.0f) : 0.0f;
    float sphi = std::sqrt(std::max(0.0f, 1.0f - cphi * cphi));
    if (y < 0) sphi = -sphi;
    float st = std::sin(theta);
    return Vec3(std::cos(theta), -cphi * st, sphi * st);
  }

  // Shared tail: camera-local ray (origin ol, unit direction dl) to world space; the segment
  // [t0, t1] is in camera-local distances along dl and scales with the camera transform.
  void to_world(const Vec3& ol, const Vec3& dl, float t0, float t1, Ray* r) const {
    r->o = cam_to_world.point(ol);
    Vec3 dw = cam_to_world.vector(dl);
    float s = length(dw);
    r->d = dw / s;
    r->tmin = t0 * s;
    r->tmax = t1 * s;
  }

  bool generate(float fx, float fy, const Vec2* lens_u, Ray* r) const {
    if (panorama != Panorama::None) return generate_panorama(fx, fy, lens_u, r);
    fx += window_x;
    fy += window_y;
    float nx = 2 * fx / frame_width() - 1, ny = 2 * fy / frame_height() - 1;
    auto unproject = [&](float z) {
      const float* m = inv_proj;
      float x = m[0] * nx + m[1] * ny + m[2] * z + m[3];
      float y = m[4] * nx + m[5] * ny + m[6] * z + m[7];
      float zz = m[8] * nx + m[9] * ny + m[10] * z + m[11];
      float w = m[12] * nx + m[13] * ny + m[14] * z + m[15];
      return Vec3(x / w, y / w, zz / w);
    };
    Vec3 pn = unproject(-1);
    if (ortho) {
      if (lens_u) {
        // Cycles' camera_sample_orthographic: the lens sits on the near plane around the pixel's
        // point and every lens ray aims at that point's image at focal_distance along the axis.
        Vec2 l = sample_aperture(*lens_u);
        Vec3 dl = normalize(Vec3(-l.x, -l.y, -focal_distance));
        float t0 = clip_start / -dl.z;  // Cycles starts the ray where it crosses the near plane again
        to_world(Vec3(pn.x + l.x, pn.y + l.y, -clip_start), dl, t0, t0 + (clip_end - clip_start), r);
        return true;
      }
      Vec3 local(pn.x, pn.y, 0);
      r->o = cam_to_world.point(local);
      r->d = normalize(cam_to_world.vector(Vec3(0, 0, -1)));
      r->tmin = clip_start;
      r->tmax = clip_end;
      return true;
    }
    Vec3 dl = normalize(pn);
    // clip distances are along the view axis: convert them with the pinhole ray's cosine, as
    // Cycles does for every lens ray of the pixel.
    float cz = std::max(1e-6f, -dl.z);
    if (lens_u) {
      // Cycles' camera_sample_perspective: a point on the lens, aimed at where the pinhole ray
      // meets the focal plane (view-axis distance focal_distance).
      Vec2 l = sample_aperture(*lens_u);
      Vec3 focus = dl * (std::max(focal_distance, 1e-6f) / cz);
      Vec3 lens(l.x, l.y, 0);
      to_world(lens, normalize(focus - lens), clip_start / cz, clip_end / cz, r);
      return true;
    }
    r->o = cam_to_world.point(Vec3(0, 0, 0));
    Vec3 dw = cam_to_world.vector(dl);
    float s = length(dw);
    r->d = dw / s;
    r->tmin = clip_start / cz * s;
    r->tmax = clip_end / cz * s;
    return true;
  }

  bool generate_panorama(float fx, float fy, const Vec2* lens_u, Ray* r) const {
    // Cycles maps the raster onto the view plane [0,1]^2 offset by the camera shift.
    float u = (fx + window_x) / frame_width() + shift_x, v = (fy + window_y) / frame_height() + shift_y;
    Vec3 D;
    if (!panorama_direction(u, v, &D)) {
      *r = Ray{position(), forward(), 0, -1};  // empty segment: nothing is hit
      return false;
    }
    D = normalize(D);
    Vec3 P(0, 0, 0);
    if (lens_u) {
      // Cycles' camera_sample_panorama: the lens is perpendicular to the ray and the rays of a
      // pixel meet at focal_distance along it (a sphere of focus).
      Vec2 l = sample_aperture(*lens_u);
      Vec3 U = Vec3(1, 0, 0) - D * D.x;
      // Cycles' basis degenerates on the +-X axis itself; any perpendicular basis is as good.
      U = dot(U, U) > 1e-12f ? normalize(U) : Frame(D).s;
      Vec3 V = normalize(cross(D, U));
      P = U * l.x + V * l.y;
      D = normalize(D * std::max(focal_distance, 1e-6f) - P);
    }
    // Cycles' panorama frame to Blender's camera frame: +X forward -> -Z, +Y -> -X, +Z -> +Y.
    auto to_blender = [](const Vec3& c) { return Vec3(-c.y, c.z, -c.x); };
    // Panoramic clipping is a distance along the ray (Cycles' camera_sample_to_ray).
    to_world(to_blender(P), to_blender(D), clip_start, clip_end, r);
    return true;
  }
};

}  // namespace vxpg
