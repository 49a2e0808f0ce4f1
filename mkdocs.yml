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
      - usvlab.app.api: reference/usvlab.app.api.md
      - usvlab.contract.components: reference/usvlab.contract.components.md
      - usvlab.sim.vessel: reference/usvlab.sim.vessel.md
      - usvlab.contract.families: reference/usvlab.contract.families.md
      - usvlab.contract.rollout: reference/usvlab.contract.rollout.md
      - usvlab.contract.cpa: reference/usvlab.contract.cpa.md
      - usvlab.contract.kinematics: reference/usvlab.contract.kinematics.md
      - usvlab.study.batch: reference/usvlab.study.batch.md
      - usvlab.study.store: reference/usvlab.study.store.md
      - usvlab.study.suite: reference/usvlab.study.suite.md
      - usvlab.study.report: reference/usvlab.study.report.md
      - usvlab.contract.extensions: reference/usvlab.contract.extensions.md
      - usvlab.contract.environment: reference/usvlab.contract.environment.md
      - usvlab.contract.learning: reference/usvlab.contract.learning.md
      - usvlab.contract.sensing: reference/usvlab.contract.sensing.md
      - usvlab.contract.geo: reference/usvlab.contract.geo.md
      - usvlab.app.gym: reference/usvlab.app.gym.md
      - usvlab.app.gym_vector: reference/usvlab.app.gym_vector.md
      - usvlab.app.marl: reference/usvlab.app.marl.md
  - Reproducing the paper: paper.md
  - Beyond the paper: beyond.md
  - "Seamanship: what PVO's defaults fixed": seamanship.md
  - "The sea as it is":
      - Disturbances and land in the loop: world.md
      - Disturbance models: disturbances.md
      - Land and charts: land.md
      - Published vessels: vessels.md
      - Sensors and trackers: sensing.md
      - "Recorded traffic: AIS replay": ais.md
  - Learning methods:
      - Gymnasium environments and trained policies: learning.md
      - Rewards: rewards.md
      - Multi-agent environment: marl.md
  - Batches at scale: batches.md
  - Benchmarks: benchmarks.md
  - Mutation testing: mutation.md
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
