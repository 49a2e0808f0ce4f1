"""Built-in collision-avoidance policies.

* ``none``: pure path following.
* ``vo``: velocity-obstacle search with linear prediction (the paper's baseline).
* ``pvo``: proactive velocity obstacle (the paper's method).
* ``sbg_srf``: set-based guidance with safe-radius following (Moe and Pettersen 2016).
"""

from __future__ import annotations

import usvlab

from .passthrough import NoAvoidance
from .sbg_srf import SBGSRF
from .vo import PVO, VO


@usvlab.hookimpl
def usvlab_register_avoidance(register):
    for cls in (NoAvoidance, VO, PVO, SBGSRF):
        register(cls)
