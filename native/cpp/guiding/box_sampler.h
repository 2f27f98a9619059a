// "Bounding voxel sampling": directions uniform in the solid angle of an axis-aligned box as seen
// from x, over the box faces that face x (spherical rectangles, Urena et al. 2013). Faces seen
// from behind are never used (the reference implementation's bias). Sampler and pdf share
// box_faces(), so both sides agree on which faces count and on Omega.
#pragma once
#include "voxel_grid.h"
#include "../sampling.h"
#include "../spherical_rect.h"

namespace vxpg {

constexpr float kMinFaceSolidAngle = 1e-9f;

struct BoxFaces {  // front faces: corner s, edges ex, ey, solid angle S
  Vec3 s[3], ex[3], ey[3];
  float S[3];
  int count = 0;
  float omega = 0;  // sum of front-face solid angles = solid angle of the silhouette
};

// Solid angle of the rectangle s + [0,1]ex + [0,1]ey seen from x (two Van Oosterom-Strackee
// triangles, double precision).
float rect_solid_angle(const Vec3& x, const Vec3& s, const Vec3& ex, const Vec3& ey);
// Front faces of box b as seen from x (none if x is inside the box). The one routine both the
// sampler and the pdf use, so they agree on the faces and on Omega.
BoxFaces box_faces(const Box& b, const Vec3& x);
// Uniform direction in the silhouette; returns false if no front face.
bool sample_box_direction(const BoxFaces& f, const Vec3& x, float u_face, Vec2 u, Vec3* wi);
// Slab test: does the ray x + t*w (t > 0) pierce box b?
bool ray_hits_box(const Box& b, const Vec3& x, const Vec3& w);

}  // namespace vxpg
