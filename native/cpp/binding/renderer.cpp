// Renderer (a final render's session), GuideCache, and the statistics and passes they report.
#include "binding.h"

#include <stdexcept>
#include <string>

namespace vxpg::binding {

namespace {

nb::dict stats_dict(const RenderStats& st) {
  nb::dict d;
  d["samples_done"] = st.samples_done;
  d["wall_seconds"] = st.wall_seconds;
  d["cpu_seconds"] = st.cpu_seconds;
  d["first_sample_seconds"] = st.first_sample_seconds;
  d["cancelled"] = st.cancelled;
  d["paths"] = st.paths;
  d["invalid_samples"] = st.invalid_samples;
  d["rays"] = st.work.rays;
  d["guide_evals"] = st.work.guide_evals;
  d["guide_records"] = st.work.records;
  return d;
}

}  // namespace

nb::class_<Renderer> bind_renderer(nb::module_& m) {
  nb::class_<GuideCache>(m, "GuideCache",
                         "The guide's voxel geometry of a dynamic scene, reused while its geometry is unchanged")
      .def(nb::init<>())
      .def_ro("hits", &GuideCache::hits, "renders that reused the geometry")
      .def_ro("builds", &GuideCache::builds, "renders that built it");

  return nb::class_<Renderer>(m, "Renderer")
      .def(
          "__init__",
          [](Renderer* r, std::shared_ptr<Scene> s, nb::dict settings, int threads, nb::object window,
             GuideCache* cache, CancelFlag* cancel) {
            RenderSettings rs = parse_settings(settings);  // needs the GIL
            if (!s || !s->committed()) throw std::runtime_error("Renderer: scene is not committed");
            Camera cam = s->camera();
            if (!window.is_none()) apply_window(window, "window", &cam);
            nb::gil_scoped_release nogil;  // the guide's set-up traces rays
            new (r) Renderer(std::move(s), rs, threads, &cam, cancel ? &cancel->flag : nullptr, cache);
          },
          "scene"_a, "settings"_a, "threads"_a = 0, "window"_a = nb::none(), "cache"_a = nb::none(),
          "cancel"_a = nb::none(), nb::keep_alive<1, 6>(), nb::keep_alive<1, 7>(),
          "A final-render session of the scene's camera; window (x, y, width, height), pixels from the "
          "bottom left: render only that region of the frame (border render); cache: a GuideCache kept "
          "between renders of the same dynamic scene (persistent data) to reuse the guide's geometry; "
          "cancel: a CancelFlag that stops the guide's set-up (raising Cancelled) and later passes")
      .def(
          "render",
          [](Renderer& r, int samples, double time_limit, int threads, nb::object progress) {
            std::string cb_error;
            ProgressFn fn;
            if (!progress.is_none()) {
              fn = [&](int done, int total, float frac) -> bool {
                nb::gil_scoped_acquire gil;
                bool keep = true;
                try {
                  nb::object res = progress(done, total, frac);
                  if (!res.is_none() && !nb::cast<bool>(res)) keep = false;
                } catch (nb::python_error& e) {
                  cb_error = e.what();
                  keep = false;
                }
                if (PyErr_CheckSignals() != 0) {
                  PyErr_Clear();
                  keep = false;
                }
                return keep;
              };
            }
            RenderStats st;
            {
              nb::gil_scoped_release nogil;
              st = r.render(samples, time_limit, threads, fn);
            }
            nb::dict d = stats_dict(st);
            d["callback_error"] = cb_error;
            return d;
          },
          "samples"_a, "time_limit"_a = 0.0, "threads"_a = 0, "progress"_a = nb::none(),
          "Render `samples` more samples per pixel (or until time_limit seconds, or until adaptive sampling converges) "
          "on `threads` threads (0: all); progress(done, total, fraction) is called from the calling thread and may "
          "return False to stop. Returns the statistics dict.")
      .def("cancel", &Renderer::cancel, "Stop render() at the next tile (safe from any thread).")
      .def_prop_ro("samples_done", &Renderer::samples_done, "Samples per pixel accumulated so far.")
      .def_prop_ro("converged", &Renderer::converged,
                   "Adaptive sampling: every pixel reached the noise threshold (no more passes run)")
      .def_prop_ro(
          "adaptive_min_samples", [](const Renderer& r) { return r.convergence().min_samples(); },
          "Adaptive sampling: samples every pixel gets before convergence is checked (0: off)")
      .def(
          "passes",
          [](const Renderer& r) {
            nb::dict out;
            const size_t h = size_t(r.film().height), w = size_t(r.film().width);
            for (const FilmPass& p : r.passes())
              out[p.name.c_str()] = make_array<float>({h, w, size_t(p.channels)}, p.pixels);
            return out;
          },
          "The averaged passes by Blender name: (height, width, channels) float32, rows bottom-up.")
      .def_prop_ro("memory_bytes", &Renderer::memory_bytes,
                   "Bytes this render holds now: film, adaptive sampling, the guide and its records.")
      .def_static(
          "bytes_per_pixel", [](nb::dict settings) { return Renderer::bytes_per_pixel(parse_settings(settings)); },
          "Native bytes per pixel a render with these settings allocates (the up-front memory guard).")
      .def_prop_ro(
          "guiding", [](const Renderer& r) { return r.guide() != nullptr; }, "Whether this render has a guide.")
      .def(
          "guide_stats",
          [](const Renderer& r) {
            nb::dict d;
            if (!r.guide()) return d;
            const GuideStats& st = r.guide()->stats();
            d["rebuilds"] = st.rebuilds;
            d["populated_voxels"] = st.populated;
            d["supervoxels"] = st.clusters;
            d["superpixels"] = st.superpixels;
            d["build_seconds"] = st.build_seconds;
            d["injections"] = st.injections;
            d["estimator"] = r.guide()->path_mode() ? "PATH" : "PAPER";
            d["injections_per_pass"] = st.injections_per_pass;
            if (const GuidingTrial* t = r.trial()) {
              d["adaptive_decision"] = to_string(t->decision());
              d["adaptive_decided_at_pass"] = t->decided_at_pass();
              auto strat = [](const GuidingTrial::Strategy& s) {
                nb::dict e;
                e["passes"] = s.passes;
                e["work"] = s.work;
                e["rel_var"] = s.rel_var;
                e["efficiency"] = s.efficiency;
                return e;
              };
              d["adaptive_guided"] = strat(t->guided());
              d["adaptive_unguided"] = strat(t->unguided());
            } else {
              d["adaptive_decision"] = "OFF";
            }
            if (r.guide()->path_mode()) {
              const PathGuideCounts& c = st.path;
              d["region_tables"] = st.region_tables;
              d["region_entries"] = st.region_entries;
              d["merge_seconds"] = st.merge_seconds;
              d["merge_tail_seconds"] = st.merge_tail_seconds;
              std::vector<double> acc;
              std::vector<uint64_t> att;
              for (int b = 0; b < kStatBounces; ++b) {
                att.push_back(c.attempts[b]);
                acc.push_back(c.attempts[b] ? double(c.accepts[b]) / double(c.attempts[b]) : 0.0);
              }
              d["guided_attempts_per_bounce"] = att;
              d["acceptance_per_bounce"] = acc;
              d["guided_fraction"] = c.continuations ? double(c.guided) / double(c.continuations) : 0.0;
              d["primary_injections"] = st.primary_injections;
            }
            return d;
          },
          "The guide's statistics (rebuilds, voxels, tables, acceptance, the adaptive trial's decision); empty without "
          "a guide.")
      .def(
          "guide_rebuild",
          [](Renderer& r) {
            if (!r.guide()) throw std::runtime_error("guiding is off");
            nb::gil_scoped_release nogil;
            r.guide()->rebuild();
          },
          "Test hook: rebuild the guide from the records gathered so far.")
      .def(
          "guide_dump",
          [](const Renderer& r) {
            const Guide* g = r.guide();
            if (!g) throw std::runtime_error("guiding is off");
            auto vox = g->voxels();
            size_t k = vox.size();
            std::vector<int64_t> cell(k);
            std::vector<float> lo(3 * k), hi(3 * k), E(k), mean(k);
            std::vector<int32_t> cl(k), cnt(k);
            for (size_t i = 0; i < k; ++i) {
              cell[i] = vox[i].cell;
              E[i] = vox[i].E;
              mean[i] = vox[i].mean;
              cl[i] = vox[i].cluster;
              cnt[i] = int32_t(vox[i].count);
              for (int a = 0; a < 3; ++a) {
                lo[3 * i + a] = vox[i].box.lo[a];
                hi[3 * i + a] = vox[i].box.hi[a];
              }
            }
            const Film& f = r.film();
            std::vector<int32_t> labels(size_t(f.width) * f.height);
            for (size_t i = 0; i < labels.size(); ++i) labels[i] = g->superpixel_label(i);
            nb::dict d;
            const VoxelGrid& gr = g->grid();
            d["grid_origin"] = std::vector<float>{gr.origin.x, gr.origin.y, gr.origin.z};
            d["grid_cell"] = gr.cell;
            d["grid_n"] = gr.n;
            d["cell"] = make_array<int64_t>({k}, cell);
            d["box_lo"] = make_array<float>({k, 3}, lo);
            d["box_hi"] = make_array<float>({k, 3}, hi);
            d["importance"] = make_array<float>({k}, E);
            d["mean"] = make_array<float>({k}, mean);
            d["count"] = make_array<int32_t>({k}, cnt);
            d["cluster"] = make_array<int32_t>({k}, cl);
            d["superpixel"] = make_array<int32_t>({size_t(f.height), size_t(f.width)}, labels);
            d["superpixel_cluster_pmf"] =
                make_array<float>({size_t(g->num_superpixels()), size_t(g->num_clusters())}, g->superpixel_table());
            const GuideStats& st = g->stats();
            d["rebuilds"] = st.rebuilds;
            d["populated"] = st.populated;
            d["clusters"] = st.clusters;
            d["superpixels"] = st.superpixels;
            d["build_seconds"] = st.build_seconds;
            d["injections"] = st.injections;
            d["last_rebuild_pass"] = st.last_rebuild_pass;
            d["injections_at_last_rebuild"] = st.injections_at_last_rebuild;
            d["ready"] = g->ready();
            return d;
          },
          "Debug: the guide's voxels (cell, boxes, importance, cluster), superpixel labels and tables.");
}

}  // namespace vxpg::binding
