#include "memory.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

namespace vxpg {

namespace {

size_t mem_available() {
  if (FILE* f = std::fopen("/proc/meminfo", "r")) {
    char line[256];
    size_t kib = 0;
    bool found = false;
    while (!found && std::fgets(line, sizeof line, f))
      found = std::strncmp(line, "MemAvailable:", 13) == 0 && std::sscanf(line + 13, "%zu", &kib) == 1;
    std::fclose(f);
    if (found) return kib * 1024;
  }
  long pages = sysconf(_SC_PHYS_PAGES), size = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && size > 0 ? size_t(pages) * size_t(size) : size_t(16) << 30;
}

}  // namespace

size_t available_memory() {
  size_t avail = mem_available();
  rlimit lim{};
  if (getrlimit(RLIMIT_AS, &lim) == 0 && lim.rlim_cur != RLIM_INFINITY) {
    size_t vm_pages = 0;
    if (FILE* f = std::fopen("/proc/self/statm", "r")) {
      if (std::fscanf(f, "%zu", &vm_pages) != 1) vm_pages = 0;
      std::fclose(f);
    }
    const long page = sysconf(_SC_PAGE_SIZE);
    const size_t used = vm_pages * size_t(page > 0 ? page : 4096);
    avail = std::min(avail, size_t(lim.rlim_cur) > used ? size_t(lim.rlim_cur) - used : 0);
  }
  return avail;
}

}  // namespace vxpg
