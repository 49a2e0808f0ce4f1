"""Transitional alias of usvlab.contract.cpa (removed once every caller is moved)."""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("usvlab.contract.cpa")
