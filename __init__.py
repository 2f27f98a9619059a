# Extension root: Blender imports this package; everything lives in addon/.
# The add-on needs numpy: official Blender builds bundle it, but Debian's blender package runs the
# system Python, where it is the separate python3-numpy package. Without it, enabling the add-on
# fails with that advice instead of a bare ModuleNotFoundError deep in the exporter.
try:
    import numpy  # noqa: F401
except ImportError as _numpy_error:
    _MISSING_NUMPY = _numpy_error

    def register():
        raise ImportError("VXPG needs numpy, which this Blender's Python does not have (Debian/Ubuntu "
                          "blender package: apt-get install python3-numpy; official Blender builds "
                          "include it)") from _MISSING_NUMPY

    def unregister():
        pass
else:
    from .addon import register, unregister  # noqa: F401
