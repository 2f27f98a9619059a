// InteractiveRenderer: the viewport's progressive renderer on its own thread.
#include "binding.h"

#include <algorithm>
#include <stdexcept>

#include "../interactive.h"

namespace vxpg::binding {

void bind_interactive(nb::module_& m) {
  nb::class_<InteractiveRenderer>(m, "InteractiveRenderer")
      .def(nb::init<int>(), "threads"_a = 0)
      .def(
          "start",
          [](InteractiveRenderer& ir, std::shared_ptr<Scene> s, nb::dict settings, nb::dict camera,
             int preview_pixel_size, int max_samples, bool aux) {
            if (!s || !s->committed()) throw std::runtime_error("start: scene is not committed");
            InteractiveJob job;
            job.scene = std::move(s);
            job.settings = parse_settings(settings);
            job.camera = parse_camera(camera);
            if (job.camera.width <= 0 || job.camera.height <= 0) throw std::invalid_argument("start: empty view");
            job.preview_pixel_size = std::max(1, preview_pixel_size);
            job.max_samples = max_samples;
            job.aux = aux;
            nb::gil_scoped_release nogil;
            return ir.start(std::move(job));
          },
          "scene"_a, "settings"_a, "camera"_a, "preview_pixel_size"_a = 4, "max_samples"_a = 0, "aux"_a = false,
          "Start a progressive job (stopping the current one); aux: publish albedo and normal for the "
          "denoiser with every full-resolution image. Returns the job id.")
      .def(
          "stop",
          [](InteractiveRenderer& ir) {
            nb::gil_scoped_release nogil;
            ir.stop();
          },
          "Stop the running job and wait for its thread.")
      .def("set_paused", &InteractiveRenderer::set_paused,
           "Pause or resume the running job (the viewport while Blender plays back or is hidden).")
      .def_prop_ro("paused", &InteractiveRenderer::paused, "Whether the job is paused.")
      .def(
          "frame",
          [](const InteractiveRenderer& ir, uint64_t since) -> nb::object {
            InteractiveFrame f;
            {
              nb::gil_scoped_release nogil;
              if (!ir.frame(since, &f)) return nb::none();
            }
            nb::dict d;
            d["width"] = f.width;
            d["height"] = f.height;
            d["samples"] = f.samples;
            d["preview"] = f.preview;
            d["version"] = f.version;
            d["job"] = f.job;
            d["pixels"] = make_array<float>({size_t(f.height), size_t(f.width), 4}, f.rgba);
            const std::vector<size_t> s3{size_t(f.height), size_t(f.width), 3};
            d["albedo"] = f.albedo.empty() ? nb::none() : nb::object(nb::cast(make_array<float>(s3, f.albedo)));
            d["normal"] = f.normal.empty() ? nb::none() : nb::object(nb::cast(make_array<float>(s3, f.normal)));
            return d;
          },
          "since"_a = 0,
          "The newest image published after version `since` (None if none yet): dict of pixels (h, w, 4), "
          "albedo/normal (with aux), samples, whether it is a preview, version and job.")
      .def(
          "status",
          [](const InteractiveRenderer& ir) {
            auto st = ir.status();
            nb::dict d;
            d["job"] = st.job;
            d["version"] = st.version;
            d["samples"] = st.samples;
            d["running"] = st.running;
            d["idle"] = st.idle;
            d["job_seconds"] = st.job_seconds;
            d["first_frame_seconds"] = st.first_frame_seconds;
            d["samples_per_second"] = st.samples_per_second;
            d["error"] = st.error;
            d["guide_cache_hits"] = st.guide_cache_hits;
            d["guide_cache_builds"] = st.guide_cache_builds;
            return d;
          },
          "The job's state: id, version, samples, running/idle, timings, error text, guide-cache use.");
}

}  // namespace vxpg::binding
