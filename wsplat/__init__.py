"""wsplat: differentiable Gaussian splatting in NVIDIA Warp, on CUDA and CPU, with a PyTorch bridge.

    import wsplat
    out = wsplat.render(means, opacities, colors, camera_from_world, K, width, height, radii=radii)

See docs/wsplat.md for the conventions and the exact rendering rules.
"""

import warp as _wp

# Keep Warp's start-up banner and per-module load lines out of users' logs; warnings still show.
if _wp.config.log_level < _wp.LOG_WARNING:
    _wp.config.log_level = _wp.LOG_WARNING
_wp.init()

from . import launcher  # noqa: E402  (fast kernel launches, for code that adds its own kernels)
from . import settings  # noqa: E402  (which compositing kernels run, CPU threads per render)
from .render import render  # noqa: E402
from .settings import Settings, configure  # noqa: E402
from .types import RenderOutput  # noqa: E402
from .visibility import VisibilityOutput, visibility  # noqa: E402

__all__ = ["render", "RenderOutput", "visibility", "VisibilityOutput", "launcher", "settings", "Settings", "configure"]
__version__ = "0.1.0"
