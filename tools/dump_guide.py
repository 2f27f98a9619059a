"""Dump and draw the VXPG guiding structures of a scene (voxels, supervoxels, superpixels and the
superpixel x supervoxel table) after N progressive sample passes.

  python tools/dump_guide.py scene.blend --out guide.npz [--samples N] [--resolution W H]
      [--png PREFIX] [--threads N] [--seed N] [--mode PROGRESSIVE|REFERENCE] [--set name=value ...]

The .npz holds every array and number of Renderer.guide_dump() plus 'combined' (the rendered
image, rows top-down). With --png PREFIX it writes
  PREFIX_voxels_importance.png  populated voxels' geometry boxes in top / front / side view,
                                coloured by log10 importance
  PREFIX_voxels_cluster.png     the same, coloured by supervoxel cluster
  PREFIX_superpixels.png        superpixel labels next to the Combined image
  PREFIX_superpixel_pmf.png     heat map of P(cluster | superpixel)
and prints every path written (the last line is a JSON summary).
"""
import argparse
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def parse_args(argv):
    if "--" in argv:  # `blender -b -P tools/dump_guide.py -- args` style
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(prog="dump_guide", description=__doc__.split("\n\n")[0])
    ap.add_argument("blend")
    ap.add_argument("--out", required=True, help="output .npz path")
    ap.add_argument("--samples", type=int, default=16, help="progressive sample passes to render (default 16)")
    ap.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"), help="default: the file's resolution")
    ap.add_argument("--png", metavar="PREFIX", help="write PNG views PREFIX_*.png")
    ap.add_argument("--threads", type=int, default=0, help="0 = all cores")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--mode", choices=["PROGRESSIVE", "REFERENCE"])
    ap.add_argument("--set", action="append", default=[], metavar="name=value",
                    help="any scene.vxpg setting, e.g. --set guiding_resolution=32")
    return ap.parse_args(argv)


from vxpg_render import _coerce  # noqa: E402  (one --set parser for both CLIs)


def render_guide(args):
    """Open the .blend, render args.samples passes with guiding on; (renderer, width, height)."""
    os.environ.setdefault("BLENDER_USER_RESOURCES", os.path.join(ROOT, "build", "blender_user"))
    import bpy
    sys.path.insert(0, ROOT)
    import addon
    from addon.export import export_depsgraph
    from addon.final_render import resolution, settings_dict
    from addon.native import core
    import atexit
    addon.register()
    atexit.register(addon.unregister)  # Blender 4.5's bpy hangs at exit otherwise
    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
    scene = bpy.context.scene
    p = scene.vxpg
    p.use_guiding = True
    p.guiding_adaptive = False
    p.guiding_estimator = 'PAPER'  # the dump shows the paper's tables (superpixels, supervoxels)
    if args.seed is not None:
        p.seed = args.seed
    if args.mode:
        p.guiding_mode = args.mode
    for item in args.set:
        if "=" not in item:
            raise SystemExit(f"error: --set expects name=value, got '{item}'")
        name, value = item.split("=", 1)
        setattr(p, name, _coerce(p, name, value))
    if args.resolution:
        w, h = args.resolution
    else:
        w, h = resolution(scene)
    if w <= 0 or h <= 0:
        raise SystemExit("error: resolution must be positive")
    ex = export_depsgraph(bpy.context.evaluated_depsgraph_get(), w, h)
    for msg in ex.report.warnings:
        print(msg, file=sys.stderr)
    r = core().Renderer(ex.scene, settings_dict(scene, p), args.threads)
    r.render(max(1, args.samples), 0.0, args.threads, None)
    return r, w, h


def dump_arrays(r):
    import numpy as np
    d = r.guide_dump()
    out = {k: np.asarray(v) for k, v in d.items()}
    # Native rows are bottom-up (like RenderPass.rect); store images top-down for viewing.
    out["superpixel"] = out["superpixel"][::-1].copy()
    out["combined"] = np.asarray(r.passes()["Combined"])[::-1].copy()
    return out


def _box_patches(ax, lo, hi, a, b, colors):
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle
    rects = [Rectangle((l[a], l[b]), max(h[a] - l[a], 1e-9), max(h[b] - l[b], 1e-9)) for l, h in zip(lo, hi)]
    pc = PatchCollection(rects, facecolors=colors, edgecolors=colors, linewidths=0.3, alpha=0.6)
    ax.add_collection(pc)


def draw_voxels(data, values, path, title, cmap, label, discrete=False):
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib import cm, colors as mcolors
    lo, hi = data["box_lo"], data["box_hi"]
    o = np.asarray(data["grid_origin"], np.float64)
    ext = float(data["grid_cell"]) * int(data["grid_n"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 5.4), constrained_layout=True)
    if len(values):
        vmin, vmax = float(np.min(values)), float(np.max(values))
    else:
        vmin, vmax = 0.0, 1.0
    if vmax <= vmin:
        vmax = vmin + 1
    if discrete:
        levels = int(vmax - vmin + 1)
        if levels <= 40:  # qualitative: tab20 + tab20b, one colour per cluster
            base = [plt.get_cmap("tab20")(i) for i in range(20)] + [plt.get_cmap("tab20b")(i) for i in range(20)]
            cmap_obj = mcolors.ListedColormap(base[:levels])
        else:
            cmap_obj = plt.get_cmap("nipy_spectral", levels)
    else:
        cmap_obj = plt.get_cmap(cmap)
    norm = mcolors.Normalize(vmin - 0.5, vmax + 0.5) if discrete else mcolors.Normalize(vmin, vmax)
    rgba = cmap_obj(norm(values)) if len(values) else np.zeros((0, 4))
    # Draw far boxes first so nearer ones cover them in each view.
    views = [("top (x-y)", 0, 1, 2), ("front (x-z)", 0, 2, 1), ("side (y-z)", 1, 2, 0)]
    names = "xyz"
    for ax, (name, a, b, depth) in zip(axes, views):
        order = np.argsort(lo[:, depth]) if name.startswith("top") else np.argsort(-lo[:, depth])
        if len(order):
            _box_patches(ax, lo[order], hi[order], a, b, rgba[order])
        ax.set_xlim(o[a], o[a] + ext)
        ax.set_ylim(o[b], o[b] + ext)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        if len(lo):
            pad = 0.03 * ext
            ax.set_xlim(lo[:, a].min() - pad, hi[:, a].max() + pad)
            ax.set_ylim(lo[:, b].min() - pad, hi[:, b].max() + pad)
    fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap_obj), ax=axes, shrink=0.8, label=label)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_superpixels(data, path):
    import matplotlib.pyplot as plt
    import numpy as np
    lab = data["superpixel"].astype(np.float64)
    lab[lab < 0] = np.nan
    img = np.asarray(data["combined"], np.float64)[..., :3]
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), constrained_layout=True)
    n = max(1, int(data["superpixels"]))
    im = axes[0].imshow(lab, cmap=plt.get_cmap("tab20", min(n, 20)) if n <= 20 else "nipy_spectral",
                        interpolation="nearest")
    axes[0].set_title(f"superpixel labels ({n} superpixels, background blank)")
    fig.colorbar(im, ax=axes[0], shrink=0.8)
    # Simple display transform: exposure to the 99th percentile, then sRGB-like gamma.
    scale = np.percentile(img, 99) if np.any(img > 0) else 1.0
    axes[1].imshow(np.clip(img / max(scale, 1e-12), 0, 1) ** (1 / 2.2), interpolation="nearest")
    axes[1].set_title(f"Combined ({int(data['rebuilds'])} rebuilds, {int(data['injections'])} injections)")
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_pmf(data, path):
    import matplotlib.pyplot as plt
    import numpy as np
    pmf = np.asarray(data["superpixel_cluster_pmf"], np.float64)
    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    if pmf.size == 0:
        pmf = np.zeros((1, 1))
    im = ax.imshow(pmf, aspect="auto", cmap="viridis", interpolation="nearest")
    ax.set_xlabel("supervoxel cluster c")
    ax.set_ylabel("superpixel s")
    ax.set_title("P(c | s)")
    fig.colorbar(im, ax=ax, label="probability")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_all(data, prefix):
    import matplotlib
    matplotlib.use("Agg")
    import numpy as np
    d = os.path.dirname(os.path.abspath(prefix))
    os.makedirs(d, exist_ok=True)
    paths = {k: f"{prefix}_{k}.png" for k in ("voxels_importance", "voxels_cluster", "superpixels", "superpixel_pmf")}
    imp = np.asarray(data["importance"], np.float64)
    logimp = np.log10(np.maximum(imp, 1e-30)) if len(imp) else imp
    n = len(imp)
    draw_voxels(data, logimp, paths["voxels_importance"], f"{n} populated voxels by importance E_v", "inferno",
                "log10 E_v")
    draw_voxels(data, np.asarray(data["cluster"]), paths["voxels_cluster"],
                f"{n} populated voxels by supervoxel ({int(data['clusters'])} clusters)", None, "cluster",
                discrete=True)
    draw_superpixels(data, paths["superpixels"])
    draw_pmf(data, paths["superpixel_pmf"])
    return paths


def main(argv):
    args = parse_args(argv)
    if not os.path.isfile(args.blend):
        raise SystemExit(f"error: no such file: {args.blend}")
    import numpy as np
    r, w, h = render_guide(args)
    data = dump_arrays(r)
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    np.savez_compressed(out, **data)
    print(out)
    written = {"npz": out}
    if args.png:
        for k, p in draw_all(data, args.png).items():
            print(os.path.abspath(p))
            written[k] = os.path.abspath(p)
    summary = {"resolution": [w, h], "samples": r.samples_done, **{k: data[k].item() for k in (
        "rebuilds", "populated", "clusters", "superpixels", "injections", "last_rebuild_pass",
        "injections_at_last_rebuild", "ready", "build_seconds")}, "files": written}
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
