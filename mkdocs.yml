site_name: invpend
site_description: Swing-up and balance of the cart-pole with reinforcement learning and classical control
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
exclude_docs: |
  hooks.py
  griffe_roles.py
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            docstring_style: sphinx
            show_if_no_docstring: true
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 3
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - The environment: guide/environment.md
      - Simulating a controller: guide/simulate.md
      - Training: guide/train.md
      - From Python: guide/python.md
      - Sweeps: guide/sweep.md
      - Reproducing the paper: guide/reproduce.md
      - Robustness: guide/robustness.md
      - Your own rig: guide/own-rig.md
      - Deploying: guide/deploy.md
      - On the microcontroller: guide/microcontroller.md
  - The rig link protocol: protocol.md
  - The task: task.md
  - Architecture: architecture.md
  - API reference: api.md
  - Results: reproduction/results.md
  - Benchmarks: benchmarks.md
  - Contributing: contributing.md
  - Changelog: changelog.md
