// The vxpg_core._core module: one function per concern registers its classes (binding.h).
#include "binding.h"

#include <algorithm>

#include "../memory.h"
#include "../selfcheck.h"

using namespace vxpg;
using namespace vxpg::binding;

NB_MODULE(_core, m) {
  m.doc() = "VXPG native core: Embree path tracer";

  // Esc during the BVH build or the guide's set-up (an Exception, not a RuntimeError: code that
  // falls back on errors must not swallow a cancel).
  nb::exception<Cancelled>(m, "Cancelled");
  nb::class_<CancelFlag>(m, "CancelFlag",
                         "Set from any thread (e.g. a watcher polling Blender's Esc) to stop Scene.commit and "
                         "Renderer(...) set-up early; they then raise Cancelled. Once set it stays set (the "
                         "phases read it more than once), so a new render takes a new flag.")
      .def(nb::init<>())
      .def(
          "set", [](CancelFlag& c) { c.flag = true; },
          "Ask the running commit or set-up to stop (safe from any thread).")
      .def("is_set", [](const CancelFlag& c) { return c.flag.load(); }, "Whether set() was called.");

  m.def(
      "abi_selfcheck",
      [] {
        SelfCheck r = abi_selfcheck();
        nb::dict d;
        d["ok"] = r.ok;
        d["hit_ok"] = r.hit_ok;
        d["canary_intact"] = r.canary_intact;
        d["runtime_version"] = r.runtime_version;
        d["header_version"] = r.header_version;
        d["native_ray8"] = r.ray8;
        d["native_ray16"] = r.ray16;
        d["packet_width"] = std::min(r.packet_width, 8);
        d["embree_library_file"] = r.library_file;
        return d;
      },
      "Check the Embree library loaded at run time against the headers the core was built with (versions, a test hit, "
      "a struct-layout canary, packet support); a dict with 'ok' and the details.");
  m.def("available_memory", &available_memory,
        "Bytes this process may still allocate: the kernel's MemAvailable, or what is left under an "
        "address-space limit (ulimit -v, RLIMIT_AS) if that is less. The basis of every automatic memory "
        "limit (film guard, texture limit, decode budget).");
  m.def("process_cpu_seconds", &process_cpu_seconds,
        "CPU seconds this process has used, user + system, all threads (the benchmarks' time base).");

  nb::class_<Scene> scene = bind_scene(m);
  bind_scene_hooks(scene);
  nb::class_<Renderer> renderer = bind_renderer(m);
  bind_guide_hooks(m, renderer);
  bind_interactive(m);
  bind_sampling_hooks(m);
  bind_graph_modes(m);
  m.def(
      "default_settings",
      [] {
        nb::dict out;
        parse_settings(nb::dict(), &out);
        return out;
      },
      "The render settings dict's keys with the defaults the core uses for absent keys (the add-on's "
      "property defaults are tested against these).");
}
