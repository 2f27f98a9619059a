// A ray: origin, unit direction and the part [tmin, tmax] of it that counts (a camera's clip
// range, a shadow ray's distance to its light, what is left after a transparent surface).
#pragma once
#include "math.h"

namespace vxpg {

struct Ray {
  Vec3 o, d;
  float tmin = 0, tmax = kInf;
  Vec3 at(float t) const { return o + d * t; }
};

}  // namespace vxpg
