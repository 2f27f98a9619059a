"""Render-properties panels, following Cycles' layout. Built-in panels that work for any engine
(output, format, colour management, ...) are reused by adding VXPG to their COMPAT_ENGINES."""
from __future__ import annotations

from typing import TYPE_CHECKING

import bpy

if TYPE_CHECKING:
    from collections.abc import Iterator

ENGINE = "VXPG"

# Built-in panels that make no sense for VXPG (Cycles keeps a similar exclude list).
_EXCLUDE = {
    "DATA_PT_light", "DATA_PT_spot", "DATA_PT_area", "DATA_PT_sunlight", "DATA_PT_lightprobe",
    "MATERIAL_PT_preview", "VIEWLAYER_PT_layer_passes", "RENDER_PT_simplify", "RENDER_PT_eevee_performance",
    "RENDER_PT_freestyle", "EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface",
    "EEVEE_MATERIAL_PT_settings", "EEVEE_WORLD_PT_surface",
}
_patched: list[type[bpy.types.Panel]] = []


class VXPGPanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.engine in cls.COMPAT_ENGINES

    def split_layout(self) -> bpy.types.UILayout:
        """The panel's layout with labels left of the values, as Cycles' panels draw."""
        self.layout.use_property_split = True
        return self.layout


def _column(layout: bpy.types.UILayout, data: bpy.types.AnyType, names: tuple[str | tuple[str, str], ...],
            **kw: object) -> bpy.types.UILayout:
    """An aligned column of data's properties; a (name, text) pair relabels one."""
    col = layout.column(align=True, **kw)
    for n in names:
        name, text = n if isinstance(n, tuple) else (n, None)
        if text is None:
            col.prop(data, name)
        else:
            col.prop(data, name, text=text)
    return col


class RENDER_PT_vxpg_sampling(VXPGPanel, bpy.types.Panel):
    bl_label = "Sampling"

    def draw(self, context: bpy.types.Context) -> None:
        p = context.scene.vxpg
        layout = self.split_layout()
        row = layout.row(heading="Noise Threshold")
        row.prop(p, "use_adaptive_sampling", text="")
        sub = row.row()
        sub.active = p.use_adaptive_sampling
        sub.prop(p, "adaptive_threshold", text="")
        col = layout.column(align=True)
        col.prop(p, "samples", text="Max Samples" if p.use_adaptive_sampling else "Samples")
        sub = col.column(align=True)
        sub.active = p.use_adaptive_sampling
        sub.prop(p, "adaptive_min_samples")
        col.prop(p, "time_limit")
        _column(layout, p, ("seed", "use_animated_seed", "sampling_pattern"))
        layout.prop(p, "use_light_tree")


class RENDER_PT_vxpg_viewport(VXPGPanel, bpy.types.Panel):
    bl_label = "Viewport"
    bl_parent_id = "RENDER_PT_vxpg_sampling"

    def draw(self, context: bpy.types.Context) -> None:
        _column(self.split_layout(), context.scene.vxpg,
                (("viewport_samples", "Samples"), "viewport_pixel_size", "viewport_pause"))


class RENDER_PT_vxpg_denoising(VXPGPanel, bpy.types.Panel):
    bl_label = "Denoise"
    bl_parent_id = "RENDER_PT_vxpg_sampling"

    def draw(self, context: bpy.types.Context) -> None:
        p = context.scene.vxpg
        layout = self.split_layout()
        _column(layout, p, (("use_denoising", "Render"), ("use_viewport_denoising", "Viewport")), heading="Denoise")
        col = layout.column()
        col.active = p.use_denoising or p.use_viewport_denoising
        col.prop(p, "denoising_input_passes")
        sub = col.column()
        sub.active = p.denoising_input_passes != 'RGB'
        sub.prop(p, "denoising_prefilter")
        col.prop(p, "denoising_quality")
        sub = col.column()
        sub.active = p.use_viewport_denoising
        sub.prop(p, "viewport_denoising_start_sample")


class RENDER_PT_vxpg_guiding(VXPGPanel, bpy.types.Panel):
    bl_label = "Guiding"

    def draw_header(self, context: bpy.types.Context) -> None:
        self.layout.prop(context.scene.vxpg, "use_guiding", text="")

    def draw(self, context: bpy.types.Context) -> None:
        p = context.scene.vxpg
        layout = self.split_layout()
        layout.active = p.use_guiding
        layout.prop(p, "guiding_adaptive")
        layout.prop(p, "guiding_estimator")
        col = _column(layout, p, ("guiding_resolution", "guiding_fit_to_primary"))
        if p.guiding_estimator == 'PATH':
            _column(layout, p, ("guiding_learn_bsdf_fraction", "guiding_bsdf_fraction", "guiding_region_size",
                                "guiding_primary_tables"))
            return
        col.prop(p, "guiding_mode")
        _column(layout, p, ("guiding_superpixel_size", "guiding_supervoxels", "guiding_fuzzy"))
        _column(layout, p, ("guiding_mis", "guiding_second_bounce", "guiding_global_only"))


class RENDER_PT_vxpg_light_paths(VXPGPanel, bpy.types.Panel):
    bl_label = "Light Paths"

    def draw(self, context: bpy.types.Context) -> None:
        p = context.scene.vxpg
        layout = self.split_layout()
        _column(layout, p, ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces"),
                heading="Max Bounces")
        _column(layout, p, ("russian_roulette", "russian_roulette_depth"))


class RENDER_PT_vxpg_film(VXPGPanel, bpy.types.Panel):
    bl_label = "Film"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.split_layout()
        _column(layout, context.scene.vxpg, ("filter_type", "filter_width"))
        layout.prop(context.scene.render, "film_transparent", text="Transparent")


class RENDER_PT_vxpg_performance(VXPGPanel, bpy.types.Panel):
    bl_label = "Performance"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context: bpy.types.Context) -> None:
        p = context.scene.vxpg
        layout = self.split_layout()
        layout.prop(p, "threads")
        layout.prop(p, "max_film_memory")
        layout.prop(p, "max_texture_memory")
        layout.prop(context.scene.render, "use_persistent_data", text="Persistent Data")


class VIEWLAYER_PT_vxpg_passes(VXPGPanel, bpy.types.Panel):
    bl_label = "Passes"
    bl_context = "view_layer"

    def draw(self, context: bpy.types.Context) -> None:
        vl = context.view_layer
        layout = self.split_layout()
        _column(layout, vl, ("use_pass_combined", "use_pass_z", "use_pass_normal", "use_pass_position",
                             "use_pass_object_index"), heading="Data")
        _column(layout, vl.vxpg, ("use_pass_denoising_data", "use_pass_sample_count", "use_pass_guiding_debug"),
                heading="VXPG")


_classes = (RENDER_PT_vxpg_sampling, RENDER_PT_vxpg_viewport, RENDER_PT_vxpg_denoising, RENDER_PT_vxpg_guiding,
            RENDER_PT_vxpg_light_paths, RENDER_PT_vxpg_film, RENDER_PT_vxpg_performance, VIEWLAYER_PT_vxpg_passes)


def _builtin_panels() -> Iterator[type[bpy.types.Panel]]:
    for p in bpy.types.Panel.__subclasses__():
        engines = getattr(p, "COMPAT_ENGINES", None)
        if engines is not None and 'BLENDER_RENDER' in engines and p.__name__ not in _EXCLUDE:
            yield p


def register() -> None:
    for c in _classes:
        bpy.utils.register_class(c)
    for p in _builtin_panels():
        if ENGINE not in p.COMPAT_ENGINES:
            p.COMPAT_ENGINES.add(ENGINE)
            _patched.append(p)


def unregister() -> None:
    for p in _patched:
        p.COMPAT_ENGINES.discard(ENGINE)
    _patched.clear()
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
