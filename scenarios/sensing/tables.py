"""The tables of docs/sensing.md from the result stores of `make sensing-study` (usage: python tables.py STUDY_DIR).

Each store is ``<suite>-<condition>`` (conditions ``truth``, ``radar``, ``ais``); every row of the table is one
policy in one sensing condition (:func:`usvlab.study.tables.condition_table`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from usvlab.study.tables import study_tables

CONDITIONS = {
    "truth": "ground truth",
    "radar": "radar + kalman",
    "ais": "AIS (5 % dropout) + none",
}

if __name__ == "__main__":
    print(study_tables(Path(sys.argv[1]), CONDITIONS))
