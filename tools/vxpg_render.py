"""Command-line renderer for machines with only the PyPI `bpy` module (same effect as
`blender -b file.blend -E VXPG -f N`). Writes a multilayer EXR with all passes plus a PNG
preview and prints, as its last line, one JSON object with spp, wall/cpu seconds, resolution.

  python tools/vxpg_render.py scene.blend --out out.exr [--samples N] [--seed N] [--time-limit S]
      [--resolution W H] [--frames A-B] [--threads N] [--engine VXPG|CYCLES] [--denoise]
      [--set name=value ...] [--no-png] [--force]

--set assigns any scene.vxpg setting by name (e.g. --set max_bounces=8 --set use_adaptive_sampling=1
--set adaptive_threshold=0.02); `render.<name>=value` assigns scene.render settings (e.g.
render.use_persistent_data=1, render.use_border=1 render.border_min_x=0.25); `cycles.<name>=value`
assigns scene.cycles settings when rendering with --engine CYCLES.

Outputs are checked before anything loads: --out must end in .exr, no output may be the input
.blend, and existing outputs are refused unless --force. Ctrl-C cancels the current frame (its
partial image is written), skips the rest of a range, and exits 130 with "cancelled": true.
"""
import argparse
import json
import os
import re
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def parse_args(argv):
    if "--" in argv:  # `blender -b -P tools/vxpg_render.py -- args` style
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(prog="vxpg_render", description=__doc__.split("\n\n")[0])
    ap.add_argument("blend")
    ap.add_argument("--out", required=True, help="output .exr path (frame number appended for ranges)")
    ap.add_argument("--engine", default="VXPG", choices=["VXPG", "CYCLES"])
    ap.add_argument("--samples", type=int)
    ap.add_argument("--seed", type=int)
    ap.add_argument("--time-limit", type=float)
    ap.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"))
    ap.add_argument("--frames", help="A-B or N (default: the file's current frame)")
    ap.add_argument("--threads", type=int)
    ap.add_argument("--guiding", dest="guiding", action="store_true", default=None, help="VXPG path guiding on")
    ap.add_argument("--no-guiding", dest="guiding", action="store_false", help="VXPG path guiding off")
    ap.add_argument("--denoise", action="store_true", default=None,
                    help="denoise the result (Open Image Denoise; the raw image stays as the Noisy Image pass)")
    ap.add_argument("--set", action="append", default=[], metavar="name=value")
    ap.add_argument("--no-png", action="store_true", help="skip the PNG preview")
    ap.add_argument("--force", action="store_true", help="overwrite outputs that exist already")
    return ap.parse_args(argv)


def output_paths(args, frames):
    """[(frame, exr path, png path or None)], checked before anything renders: --out names an
    .exr file; no output may be the input .blend or another output; existing files only with
    --force. Raises SystemExit with the reason."""
    out = os.path.abspath(args.out)
    base, ext = os.path.splitext(out)
    if ext.lower() != ".exr":
        raise SystemExit(f"error: --out must name an .exr file (the PNG preview goes beside it), not '{args.out}'")
    plan = []
    for f in frames:
        exr = out if len(frames) == 1 else f"{base}_{f:04d}{ext}"
        png = None if args.no_png else os.path.splitext(exr)[0] + ".png"
        plan.append((f, exr, png))
    src = os.path.realpath(args.blend)
    for _, exr, png in plan:
        for p in filter(None, (exr, png)):
            if os.path.realpath(p) == src:
                raise SystemExit(f"error: refusing to overwrite the input file {args.blend} with an output")
            if os.path.isdir(p):
                raise SystemExit(f"error: output {p} is a directory")
            if os.path.exists(p) and not args.force:
                raise SystemExit(f"error: {p} exists; use --force to overwrite it")
    return plan


class Interrupt:
    """Ctrl-C (SIGINT) cancels the frame being rendered like Esc (its partial image is written)
    and stops the frame range; a second Ctrl-C quits at once."""

    def __init__(self):
        self.cancelled = False

    def install(self):
        import signal
        import threading

        def keep_cancelling():  # a render starting after the signal (export, next frame) stops too
            while True:
                fr = sys.modules.get("addon.final_render")  # None while Blender is still loading
                if fr is not None:
                    fr.request_cancel()
                time.sleep(0.05)

        def handler(signum, frame):
            if self.cancelled:
                os._exit(130)
            self.cancelled = True
            threading.Thread(target=keep_cancelling, daemon=True).start()
            print("vxpg_render: cancelling (Ctrl-C again to quit at once)", file=sys.stderr)
        signal.signal(signal.SIGINT, handler)


def _coerce(target, name, text):
    if not hasattr(target, name):
        raise SystemExit(f"error: unknown setting '{name}'")
    cur = getattr(target, name)
    if isinstance(cur, bool):
        return text.lower() in ("1", "true", "yes", "on")
    if isinstance(cur, int):
        return int(text)
    if isinstance(cur, float):
        return float(text)
    return text


def apply_settings(scene, args):
    import bpy  # noqa: F401
    p = scene.vxpg
    if args.samples is not None:
        p.samples = args.samples
    if args.seed is not None:
        p.seed = args.seed
    if args.time_limit is not None:
        p.time_limit = args.time_limit
    if args.threads is not None:
        p.threads = args.threads
    if args.guiding is not None:
        p.use_guiding = args.guiding
    if args.denoise:
        p.use_denoising = True
    if args.resolution:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100
    apply_sets(scene, args, cycles=False)


def apply_sets(scene, args, cycles):
    """The --set items: scene.vxpg / scene.render ones (cycles=False), or the cycles.* ones, which
    go after configure_cycles so that they can override its parity settings."""
    for item in args.set:
        if "=" not in item:
            raise SystemExit(f"error: --set expects name=value, got '{item}'")
        name, value = item.split("=", 1)
        if name.startswith("cycles.") != cycles:
            continue
        target = scene.vxpg
        if name.startswith("cycles."):
            target, name = scene.cycles, name[len("cycles."):]
        elif name.startswith("render."):
            target, name = scene.render, name[len("render."):]
        setattr(target, name, _coerce(target, name, value))


def configure_cycles(scene):
    """Cycles with the same settings as VXPG and none of its biasing shortcuts."""
    p, c = scene.vxpg, scene.cycles
    scene.render.engine = 'CYCLES'
    c.device = 'CPU'
    c.samples = p.samples
    c.seed = p.seed
    c.time_limit = p.time_limit
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.light_sampling_threshold = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = True
    c.caustics_refractive = True
    c.max_bounces = p.max_bounces
    c.diffuse_bounces = p.diffuse_bounces
    c.glossy_bounces = p.glossy_bounces
    c.transmission_bounces = p.transmission_bounces
    c.transparent_max_bounces = max(c.transparent_max_bounces, 8)
    c.volume_bounces = 0
    c.pixel_filter_type = p.filter_type
    c.filter_width = p.filter_width
    if p.threads:
        scene.render.threads_mode = 'FIXED'
        scene.render.threads = p.threads


def set_exr(scene):
    ims = scene.render.image_settings
    if hasattr(ims, "media_type"):  # Blender 5.0+: must precede file_format
        ims.media_type = 'MULTI_LAYER_IMAGE'
    ims.file_format = 'OPEN_EXR_MULTILAYER'
    ims.color_depth = '32'
    ims.exr_codec = 'ZIP'


def save_png(scene, path):
    import bpy
    ims = scene.render.image_settings
    saved = (getattr(ims, "media_type", None), ims.file_format, ims.color_depth)
    if saved[0] is not None:
        ims.media_type = 'IMAGE'
    ims.file_format = 'PNG'
    ims.color_mode = 'RGBA'
    ims.color_depth = '8'
    bpy.data.images['Render Result'].save_render(path, scene=scene)
    if saved[0] is not None:
        ims.media_type = saved[0]
    set_exr(scene)


def frame_list(args, scene):
    if not args.frames:
        return [scene.frame_current if scene is not None else 0]
    m = re.fullmatch(r"(-?\d+)(?:-(-?\d+))?", args.frames)
    if not m:
        raise SystemExit(f"error: --frames expects A-B or N, got '{args.frames}'")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) else a
    if b < a:
        raise SystemExit("error: --frames range is empty")
    return list(range(a, b + 1))


def main(argv):
    args = parse_args(argv)
    if not os.path.isfile(args.blend):
        raise SystemExit(f"error: no such file: {args.blend}")
    # Outputs are checked once, before loading Blender: their paths depend only on --out and
    # --frames (one frame writes --out itself, whichever frame it is).
    plan = output_paths(args, frame_list(args, None))
    interrupt = Interrupt()
    interrupt.install()
    os.environ.setdefault("BLENDER_USER_RESOURCES", os.path.join(ROOT, "build", "blender_user"))
    import bpy
    sys.path.insert(0, ROOT)
    import addon
    from addon import final_render
    addon.register()
    # Blender 4.5's bpy module hangs at exit while our property groups are registered.
    import atexit
    atexit.register(addon.unregister)
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
    scene = bpy.context.scene
    apply_settings(scene, args)
    if args.engine == 'CYCLES':
        configure_cycles(scene)
        scene.cycles.use_denoising = bool(args.denoise)
        apply_sets(scene, args, cycles=True)
    else:
        scene.render.engine = 'VXPG'
    set_exr(scene)
    scene.render.use_file_extension = False
    if not args.frames:  # the file's current frame
        plan = [(scene.frame_current, exr, png) for _, exr, png in plan]
    stats_lines = []
    bpy.app.handlers.render_stats.append(lambda info, *a: stats_lines.append(info))
    os.makedirs(os.path.dirname(plan[0][1]), exist_ok=True)
    per_frame = []
    for f, path, png in plan:
        scene.frame_set(f)
        scene.render.filepath = path
        del final_render.LAST_STATS[:]
        stats_lines.clear()
        w0, c0 = time.perf_counter(), time.process_time()
        try:
            bpy.ops.render.render(write_still=True)
        except RuntimeError as e:
            print(json.dumps({"error": str(e).strip(), "frame": f}))
            return 1
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        if png is not None:
            save_png(scene, png)
        r = scene.render
        res = [r.resolution_x * r.resolution_percentage // 100, r.resolution_y * r.resolution_percentage // 100]
        cancelled = interrupt.cancelled
        if args.engine == 'VXPG':
            st = final_render.LAST_STATS
            cancelled = cancelled or any(s["cancelled"] for s in st)
            spp = min(s["spp"] for s in st) if st else 0
            warnings = sorted({w for s in st for w in s["warnings"]})
            # (a render cancelled before its first sample has no timings)
            extra = {k: st[0].get(k) if st else None for k in ("first_sample_seconds", "export_seconds",
                                                                 "scene_seconds", "triangles", "denoise_seconds",
                                                                 "guide")}
            for key in ("adaptive", "persistent", "border"):
                if st and st[0].get(key) is not None:
                    extra[key] = st[0][key]
        else:
            spp = 0
            for line in stats_lines:
                m = re.search(r"Sample (\d+)/(\d+)", line)
                if m:
                    spp = int(m.group(1))
            warnings, extra = [], {}
        per_frame.append({"frame": f, "exr": path, "png": png, "spp": spp, "wall_seconds": wall, "cpu_seconds": cpu,
                          "resolution": res, "warnings": warnings, "cancelled": cancelled, **extra})
        if cancelled:
            break  # the partial frame is written; the rest of the range is not rendered
    summary = dict(per_frame[0]) if len(plan) == 1 else {
        "spp": min(p["spp"] for p in per_frame), "wall_seconds": sum(p["wall_seconds"] for p in per_frame),
        "cpu_seconds": sum(p["cpu_seconds"] for p in per_frame), "resolution": per_frame[0]["resolution"],
        "frames": per_frame, "warnings": sorted({w for p in per_frame for w in p["warnings"]})}
    summary["engine"] = args.engine
    summary["cancelled"] = per_frame[-1]["cancelled"]
    print(json.dumps(summary))
    return 130 if summary["cancelled"] else 0


if __name__ == "__main__":
    rc = main(sys.argv[1:])
    # Blender's module prints its own shutdown messages (e.g. leak reports) after ours; skip them
    # so the JSON stays the last line. Everything was written already.
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        import addon
        addon.unregister()
    except Exception:
        pass
    os._exit(rc)
