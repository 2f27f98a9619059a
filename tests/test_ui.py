"""The render-properties panels, drawn headless into a recording layout: every property a panel
draws exists under that name (a misspelt one would only show as an error in Blender's UI), and
every render setting is drawn by some panel (none is reachable from Python alone)."""
import types

import bpy
import pytest

from addon import ui


class RecordingLayout:
    """Stands in for bpy.types.UILayout: records (data, property) of every prop() drawn."""

    def __init__(self, drawn):
        self.drawn = drawn
        self.active = True
        self.use_property_split = False

    def row(self, **kw):
        return RecordingLayout(self.drawn)

    column = row

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.drawn.append((data, name))


def draw_panels(context):
    drawn = []
    for cls in ui._classes:
        panel = types.SimpleNamespace(layout=RecordingLayout(drawn))
        panel.split_layout = lambda p=panel: ui.VXPGPanel.split_layout(p)
        assert cls.poll(context)
        if hasattr(cls, "draw_header"):
            cls.draw_header(panel, context)
        cls.draw(panel, context)
    return drawn


@pytest.fixture
def context(empty_scene):
    scene = bpy.context.scene
    return types.SimpleNamespace(engine='VXPG', scene=scene, view_layer=scene.view_layers[0])


def test_panels_draw_existing_properties_and_every_setting(context):
    props = context.scene.vxpg
    drawn = set()
    for estimator in ('PAPER', 'PATH'):  # the Guiding panel draws one estimator's options
        props.guiding_estimator = estimator
        for adaptive in (False, True):
            props.use_adaptive_sampling = adaptive
            drawn |= {name for data, name in draw_panels(context) if data == props}
    settings = {p.identifier for p in props.bl_rna.properties if p.identifier not in ("rna_type", "name")}
    assert settings - drawn == set(), "render settings no panel draws"


def test_panels_do_not_draw_for_other_engines(context):
    context.engine = 'CYCLES'
    assert not any(cls.poll(context) for cls in ui._classes)
