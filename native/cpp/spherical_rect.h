// Uniform sampling of the solid angle a rectangle subtends (Urena, Fajardo and King, "An
// Area-Preserving Parametrization for Spherical Rectangles", EGSR 2013): the guide's bounding-box
// faces (guiding/box_sampler.h) and rectangle lights (lights.cpp), as Cycles samples its
// rectangular area lights.
#pragma once
#include "sampling.h"

namespace vxpg {

struct SphericalRect {  // rectangle s + a*ex + b*ey, a,b in [0,1], seen from o
  Vec3 o, x, y, z;      // local frame: x, y along the edges, z towards o's side (z0 < 0)
  float x0, y0, x1, y1, z0;
  double b0, b1, k, S;  // double: for small or grazing faces S is far below float's ulp of k ~ pi
};

// Set up the spherical rectangle; returns false if degenerate (solid angle ~0).
bool spherical_rect_init(const Vec3& o, const Vec3& s, const Vec3& ex, const Vec3& ey, SphericalRect* r);
Vec3 spherical_rect_sample(const SphericalRect& r, Vec2 u, float* dist = nullptr);  // unit direction from o
// (dist: the distance to the rectangle along it)

}  // namespace vxpg
