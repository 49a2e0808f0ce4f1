site_name: usvlab
site_description: A plugin-architecture research framework for collision avoidance of unmanned surface vessels
docs_dir: docs
strict: true
theme:
  name: readthedocs
nav:
  - Getting started: index.md
  - Concepts and data flow: concepts.md
  - Conventions: conventions.md
  - Scenario format: scenarios.md
  - Built-in components: components.md
  - Writing a plugin: plugin-guide.md
  - Command line: cli.md
  - Python API: api.md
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
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [framework, plugins]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
