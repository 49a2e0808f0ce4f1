"""Built-in collision-avoidance policies.

* ``none``: pure path following.
* ``vo``: velocity-obstacle search with linear prediction (the paper's baseline).
* ``pvo``: proactive velocity obstacle (the paper's method).
* ``sbg_srf``: set-based guidance with safe-radius following (Moe and Pettersen 2016).
"""

from __future__ import annotations

from collections.abc import Callable

import usvlab
from usvlab import AvoidancePolicy

from .bench import usvlab_benchmarks
from .passthrough import NoAvoidance
from .sbg_srf import SBGSRF
from .vo import PVO, VO

__all__ = ["PVO", "SBGSRF", "VO", "NoAvoidance", "usvlab_benchmarks"]


@usvlab.hookimpl
def usvlab_register_avoidance(register: Callable[[type[AvoidancePolicy]], None]) -> None:
    """Register ``none``, ``vo``, ``pvo`` and ``sbg_srf``."""
    for cls in (NoAvoidance, VO, PVO, SBGSRF):
        register(cls)
