#pragma once
#include <cmath>
#include <string>

namespace vxpg {
struct SelfCheck {
  bool ok = false, hit_ok = false, canary_intact = false, ray8 = false, ray16 = false;
  int runtime_version = 0, header_version = 0, packet_width = 4;
  std::string library_file;
};
SelfCheck abi_selfcheck();
}  // namespace vxpg
