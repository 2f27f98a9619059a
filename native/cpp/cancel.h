// Esc during a long phase that is not a sample pass (the BVH build, the guide's set-up): the
// phase stops at its next check and throws Cancelled, which the binding turns into
// vxpg_core.Cancelled, so the add-on ends the render as cancelled rather than failed.
#pragma once
#include <stdexcept>

namespace vxpg {

struct Cancelled : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace vxpg
