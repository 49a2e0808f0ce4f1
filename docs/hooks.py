"""MkDocs hook: the strict build fails while a generated section of a page is stale.

The reference sections (scenario schema, component families and parameters, command line,
Python API, the example plugin's files) are generated from the code *into the pages* and
committed, so the Markdown reads completely without a build; :mod:`usvlab.app.docgen` writes them
(``make docs-reference``, or ``python -m usvlab.app.docgen``). The build renders the committed
text as it is; this hook only checks that it is what the code generates today, and logs a
warning naming each stale page and the command (``strict: true`` turns it into an error).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

log = logging.getLogger("mkdocs.hooks.usvlab_docgen")


def on_pre_build(config: Any) -> None:
    """Warn about every stale, missing or superfluous generated page."""
    from usvlab.app.docgen import Generator

    for problem in Generator(Path(config.config_file_path).parent).problems():
        log.warning("usvlab docs: %s", problem)
