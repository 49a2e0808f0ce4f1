"""Collision-avoidance policies.

``none``: pure path following (the guidance command is passed through).
"""

from __future__ import annotations

import usvlab

from .passthrough import NoAvoidance


@usvlab.hookimpl
def usvlab_register_avoidance(register):
    register(NoAvoidance)
