"""Incremental depsgraph -> native scene sync for the viewport and for final renders with
Persistent Data (frames of an animation, repeated F12).

The native scene is dynamic (every mesh a prototype BVH under a small top level), so each kind of
edit touches only its own data:
  transform / visibility / instancing -> the instance list is rebuilt (matrices only, no mesh export)
  geometry                            -> that mesh is re-exported into its existing slot
  material                            -> that material is re-translated
  light / world                       -> lights / world re-exported (cheap)
Counters in `counts` make this testable (tests/test_viewport.py, tests/test_persistent_data.py).
For final renders (`final=True`) the world is baked like export_depsgraph does and instances take
their motion-blur matrices (`motion`) each frame.
"""
from __future__ import annotations

import time
from collections import Counter
from typing import TYPE_CHECKING

import bpy

from ..native import core
from . import (ExportReport, add_instance_groups, lights, materials, mesh, scene_warnings, textures, walk_instances,
               world)
from .images import ImageCache

if TYPE_CHECKING:
    from collections.abc import Iterable
    from collections.abc import Set as AbstractSet

    import numpy as np
    import vxpg_core
    from mathutils import Matrix

    from . import InstanceKey

# Data-blocks whose geometry is what an object renders (an update on them is a geometry edit).
_GEOMETRY_DATA = (bpy.types.Mesh, bpy.types.Curve, bpy.types.MetaBall)


def _world_ptr(scene: bpy.types.Scene) -> int | None:
    return _ptr(scene.world) if scene.world is not None else None


def _ptr(idb: bpy.types.ID) -> int:
    """Identity of the original data-block (evaluated copies are re-created by the depsgraph)."""
    o = idb.original
    return (o if o is not None else idb).as_pointer()


class SyncChanges:
    """What one sync changed, so the caller knows what must restart."""

    def __init__(self) -> None:
        self.geometry = False   # meshes or instance transforms (guide geometry boxes must be rebuilt)
        self.shading = False    # materials, lights, world
        self.settings = False   # scene render settings
        self.full = False

    @property
    def any(self) -> bool:
        return self.geometry or self.shading or self.settings or self.full


class SceneSync:
    def __init__(self, final: bool = False) -> None:
        self.final = final
        # final renders: {instance key: matrices over the shutter} of this frame
        self.motion: dict[InstanceKey, np.ndarray] | None = None
        self.report = ExportReport()
        self.scn: vxpg_core.Scene | None = None
        self.counts: Counter[str] = Counter()  # meshes, materials, lights, worlds, instance_rebuilds, full_syncs
        self._meshes: dict[tuple, int] = {}  # mesh key -> native mesh id
        self._free: list[int] = []  # native mesh slots whose data was freed (reused before growing)
        self.last_seconds = 0.0
        self._world_ptr: int | None = None
        self.cancel: vxpg_core.CancelFlag | None = None  # for the world bake and BVH builds (final renders)

    # -- full export ---------------------------------------------------------------------------
    def full(self, depsgraph: bpy.types.Depsgraph,
             motion: dict[InstanceKey, np.ndarray] | None = None) -> SyncChanges:
        try:
            return self._full(depsgraph, motion)
        except BaseException:
            self.scn = None  # half-built: the next update starts again with a full export
            self._signature = None
            raise

    def _full(self, depsgraph: bpy.types.Depsgraph, motion: dict[InstanceKey, np.ndarray] | None) -> SyncChanges:
        t0 = time.perf_counter()
        self.motion = motion
        self.report = ExportReport()
        self.scn = core().Scene()
        self.scn.set_dynamic(True)
        self.mats = materials.MaterialTable(self.scn, self.report, textures.texture_limit(depsgraph.scene))
        self.world_images = ImageCache(self.report)  # an HDRI is converted once, not per world edit
        self._meshes, self._free = {}, []
        self._sync_instances(depsgraph, dirty=set())
        self._sync_lights(depsgraph)
        self._sync_world(depsgraph)
        self.mats.images.finish()
        self.scn.commit(cancel=self.cancel)
        scene_warnings(self.scn, self.report, self.mats)
        self.counts["full_syncs"] += 1
        self.last_seconds = time.perf_counter() - t0
        ch = SyncChanges()
        ch.full = ch.geometry = ch.shading = True
        return ch

    # -- incremental ---------------------------------------------------------------------------
    def update(self, depsgraph: bpy.types.Depsgraph, updates: Iterable[bpy.types.DepsgraphUpdate],
               motion: dict[InstanceKey, np.ndarray] | None = None) -> SyncChanges:
        """Apply depsgraph.updates; returns SyncChanges (nothing changed -> .any is False)."""
        if self.scn is None:
            return self.full(depsgraph, motion)
        try:
            return self._update(depsgraph, updates, motion)
        except BaseException:
            # Half-applied (e.g. the instances cleared, their signature already updated): the
            # native scene and these tables no longer agree. Forget both; the next update
            # exports everything again instead of silently rendering with objects missing.
            self.scn = None
            self._signature = None
            raise

    def _update(self, depsgraph: bpy.types.Depsgraph, updates: Iterable[bpy.types.DepsgraphUpdate],
                motion: dict[InstanceKey, np.ndarray] | None) -> SyncChanges:
        t0 = time.perf_counter()
        ch = SyncChanges()
        dirty_meshes: set[int] = set()  # original data / object pointers with new geometry
        dirty_mats: list[bpy.types.Material] = []
        # Motion blur: matrices over the shutter move with the frame even when nothing is tagged.
        instances = motion is not None or self.motion is not None
        self.motion = motion
        lights_dirty = world_dirty = False
        for u in updates:
            idb = u.id
            if isinstance(idb, bpy.types.Object):
                if idb.type == 'LIGHT':
                    lights_dirty = True
                elif idb.type == 'CAMERA':
                    continue  # the view is set separately (set_view)
                else:
                    instances = True
                    # A plain mesh object's geometry flag is also raised by material edits; its
                    # Mesh data-block update says whether the vertices changed. Modifier stacks
                    # and curves are evaluated per object, so their flag is what counts.
                    if u.is_updated_geometry and (idb.type != 'MESH' or len(idb.modifiers) > 0):
                        dirty_meshes.add(_ptr(idb))
            elif isinstance(idb, _GEOMETRY_DATA):
                if u.is_updated_geometry:
                    dirty_meshes.add(_ptr(idb))
                    instances = True
            elif isinstance(idb, bpy.types.Material):
                dirty_mats.append(idb)
            elif isinstance(idb, bpy.types.Light):
                lights_dirty = True
            elif isinstance(idb, bpy.types.World):
                world_dirty = True
            elif isinstance(idb, bpy.types.Image):
                # Pixels edited (painting, reload): convert it again wherever it is used.
                self.world_images.clear()
                self.mats.images.forget(idb)
                dirty_mats.extend(m.evaluated_get(depsgraph) for m in bpy.data.materials if m.node_tree)
                world_dirty = True
            elif isinstance(idb, bpy.types.NodeTree):
                # A material's or world's own tree comes with that data-block's update; a node
                # group may be used anywhere.
                if not getattr(idb.original, "is_embedded_data", True):
                    dirty_mats.extend(m.evaluated_get(depsgraph) for m in bpy.data.materials if m.node_tree)
                    world_dirty = True
            elif isinstance(idb, bpy.types.Collection):
                instances = lights_dirty = True
            elif isinstance(idb, bpy.types.Scene):
                # Objects linked/unlinked, frame or render-setting changes: re-walk (cheap) and
                # let the caller re-read the settings. The world only if another one was
                # assigned (its own edits come as World updates; a final render's bake is slow).
                instances = lights_dirty = True
                world_dirty = world_dirty or self._world_ptr != _world_ptr(depsgraph.scene)
                ch.settings = True
        for mat in dirty_mats:
            if self.mats.update(mat):
                self.counts["materials"] += 1
                ch.shading = True
        if instances:
            if self._sync_instances(depsgraph, dirty_meshes):
                ch.geometry = True
        if lights_dirty:
            self._sync_lights(depsgraph)
            ch.shading = True
        if world_dirty:
            self._sync_world(depsgraph)
            ch.shading = True
        self.mats.images.finish()
        if ch.any:
            self.scn.commit(cancel=self.cancel)
            scene_warnings(self.scn, self.report, self.mats)
        self.last_seconds = time.perf_counter() - t0
        return ch

    # -- parts ---------------------------------------------------------------------------------
    def _sync_instances(self, depsgraph: bpy.types.Depsgraph, dirty: AbstractSet[int]) -> bool:
        """Re-walk the instances; export new or dirty meshes only. Returns True if anything changed."""
        scn, report = self.scn, self.report
        used: dict[tuple, int] = {}  # mesh key -> native mesh id (or -1: nothing to render)
        exported = [False]

        def mesh_id_for(obj: bpy.types.Object, slots: tuple[int, ...]) -> int:
            needs = self.mats.needs(slots)
            key = (mesh.mesh_key(obj), frozenset(needs[0]), frozenset(needs[1]))
            mid = used.get(key)
            if mid is not None:
                return mid
            old = self._meshes.get(key)
            orig = obj.original if obj.original is not None else obj
            edited = _ptr(orig) in dirty or (orig.data is not None and _ptr(orig.data) in dirty)
            if old is not None and old >= 0 and not edited:
                mid = old
            else:
                slot = old if old is not None and old >= 0 else (self._free.pop() if self._free else None)
                mid = mesh.export_mesh(scn, obj, report, replace=slot, texture_inputs=(needs, self.mats))
                if mid < 0 and slot is not None:
                    self._free.append(slot)
                self.counts["meshes"] += 1
                exported[0] = True
            used[key] = mid
            return mid

        groups = walk_instances(depsgraph, report, mesh_id_for, self.mats, geometry=True, motion=self.motion)
        signature = [(k, [m.tobytes() for m in v[0]], v[1], [m.tobytes() for m in v[2]]) for k, v in groups.items()]
        if not exported[0] and signature == getattr(self, "_signature", None) and set(used) == set(self._meshes):
            return False  # e.g. a selection change: nothing to render differently
        self._signature = signature
        scn.clear_instances()
        add_instance_groups(scn, groups)
        # Meshes no longer rendered free their memory; their slots are reused.
        for key, mid in self._meshes.items():
            if key not in used and mid >= 0 and mid not in used.values():
                scn.remove_mesh(mid)
                self._free.append(mid)
        self._meshes = {k: v for k, v in used.items() if v >= 0}
        self.counts["instance_rebuilds"] += 1
        return True

    def _sync_lights(self, depsgraph: bpy.types.Depsgraph) -> None:
        self.scn.clear_lights()
        self.scn.use_light_tree = bool(depsgraph.scene.vxpg.use_light_tree)

        def on_light(obj: bpy.types.Object, matrix: Matrix) -> None:
            lights.export_light(self.scn, obj, matrix, self.report)

        walk_instances(depsgraph, self.report, None, self.mats, on_light, geometry=False)
        self.counts["lights"] += 1

    def _sync_world(self, depsgraph: bpy.types.Depsgraph) -> None:
        self._world_ptr = _world_ptr(depsgraph.scene)
        world.export_world(self.scn, depsgraph.scene, self.report, self.world_images, bake=self.final,
                           cancel=self.cancel)
        self.counts["worlds"] += 1
