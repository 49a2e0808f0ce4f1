"""Transitional alias of usvlab.contract.kinematics (removed once every caller is moved)."""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("usvlab.contract.kinematics")
