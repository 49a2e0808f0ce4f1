site_name: usvlab
site_description: A plugin-architecture research framework for collision avoidance of unmanned surface vessels
docs_dir: docs
strict: true
theme:
  name: readthedocs
nav:
  - Getting started: index.md
  - "Tutorial: evaluate your own method": tutorial.md
  - Concepts and data flow: concepts.md
  - Conventions: conventions.md
  - Scenario format: scenarios.md
  - Built-in components: components.md
  - Writing a plugin: plugin-guide.md
  - Command line: cli.md
  - Python API:
      - Overview: api.md
      - usvlab.api: reference/usvlab.api.md
      - usvlab.components: reference/usvlab.components.md
      - usvlab.vessel: reference/usvlab.vessel.md
      - usvlab.families: reference/usvlab.families.md
      - usvlab.rollout: reference/usvlab.rollout.md
      - usvlab.cpa: reference/usvlab.cpa.md
      - usvlab.kinematics: reference/usvlab.kinematics.md
      - usvlab.batch: reference/usvlab.batch.md
      - usvlab.store: reference/usvlab.store.md
      - usvlab.suite: reference/usvlab.suite.md
      - usvlab.report: reference/usvlab.report.md
      - usvlab.extensions: reference/usvlab.extensions.md
  - Reproducing the paper: paper.md
  - Beyond the paper: beyond.md
  - Batches at scale: batches.md
  - Benchmarks: benchmarks.md
exclude_docs: |
  examples/
  hooks.py
hooks:
  - docs/hooks.py
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
# The reference sections are generated into the pages and committed (make docs-reference);
# docs/hooks.py only checks that they are up to date.
plugins:
  - search
# links and anchors between the pages are checked (strict: a broken one fails the build)
validation:
  anchors: warn
  unrecognized_links: warn
