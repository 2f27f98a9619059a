"""Persistent Data (scene.render.use_persistent_data) for final renders.

With the setting on, Blender keeps the RenderEngine instance and its render depsgraph between
frames of an animation and between F12 renders, and `depsgraph.updates` lists only what changed
since the previous frame. The engine then keeps one `PersistentScene`: a dynamic native scene
synced incrementally by the viewport's SceneSync (so unchanged meshes, their BVHs, materials and
textures stay), plus the guide's geometry cache (reused while no geometry moved).

A different depsgraph or view layer than last time means Blender started over: full export.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

from .export import ExportResult, camera, motion_matrices
from .export.sync import SceneSync
from .native import core

if TYPE_CHECKING:
    import bpy
    import vxpg_core


class PersistentScene:
    def __init__(self) -> None:
        self.sync = SceneSync(final=True)
        self.guide_cache = core().GuideCache()
        self._key: tuple[int, str] | None = None  # (depsgraph pointer, view layer) of the last frame
        self.frames = 0

    def export(self, depsgraph: bpy.types.Depsgraph, width: int, height: int, engine: bpy.types.RenderEngine,
               cancel: vxpg_core.CancelFlag | None = None) -> ExportResult:
        """ExportResult for this frame, exporting only what changed since the last one. cancel:
        a CancelFlag for the world bake and the BVH update (they raise Cancelled)."""
        t0 = time.perf_counter()
        self.sync.cancel = cancel
        key = (depsgraph.as_pointer(), depsgraph.view_layer_eval.name)
        before = dict(self.sync.counts)
        updates = list(depsgraph.updates)  # read before motion blur's frame_set re-evaluates
        motion = motion_matrices(engine, depsgraph, self.sync.report)
        if key != self._key or self.sync.scn is None:
            ch = self.sync.full(depsgraph, motion)
        else:
            self.sync.report.warnings.clear()
            ch = self.sync.update(depsgraph, updates, motion)
        self._key = key
        self.frames += 1
        scn = self.sync.scn
        cam = camera.export_camera(scn, depsgraph, width, height, self.sync.report)
        delta = {k: v - before.get(k, 0) for k, v in self.sync.counts.items() if v - before.get(k, 0)}
        # export_seconds includes the BVH update here (SceneSync commits as it goes).
        total = time.perf_counter() - t0
        stats = {"export_seconds": total, "bvh_seconds": scn.build_seconds, "scene_seconds": total,
                 "triangles": scn.num_triangles, "lights": scn.num_lights, "camera": cam,
                 "images": scn.num_images, "persistent": {"frame": self.frames, "full": ch.full, "exported": delta}}
        return ExportResult(scn, self.sync.report, stats)
