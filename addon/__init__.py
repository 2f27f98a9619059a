"""VXPG render engine add-on: registration in dependency order."""
from . import engine, properties, ui

_modules = (properties, engine, ui)


def register() -> None:
    for m in _modules:
        m.register()


def unregister() -> None:
    for m in reversed(_modules):
        m.unregister()
