// How much memory this process may still take: the one rule behind every automatic limit (the
// decoders' in-flight budget here, the add-on's film guard and texture limit via the binding).
#pragma once
#include <cstddef>

namespace vxpg {

// The kernel's MemAvailable (the machine's memory if that cannot be read), or what is left under
// an address-space limit (ulimit -v, a farm's RLIMIT_AS) if that is less.
size_t available_memory();

}  // namespace vxpg
