# Extension root: Blender imports this package; everything lives in addon/.
from .addon import register, unregister  # noqa: F401
