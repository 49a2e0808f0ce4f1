"""The tables of docs/world.md from the result stores of `make world-study` (usage: python tables.py STUDY_DIR).

Each store is ``<suite>-<condition>`` (conditions ``calm``, ``c05``, ``c10``); every row of the table is one
policy variant in one condition (:func:`usvlab.study.tables.condition_table`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from usvlab.study.tables import study_tables

CONDITIONS = {
    "calm": "calm water",
    "c05": "0.5 m/s current + 10 m/s wind",
    "c10": "1.0 m/s current + 10 m/s wind",
}

if __name__ == "__main__":
    print(study_tables(Path(sys.argv[1]), CONDITIONS))
