site_name: disinfect-nav
site_description: >-
  A Gymnasium environment and baselines for adaptive-speed navigation of a UV-C
  disinfection robot.
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  _ext/

theme:
  name: material
  # no web fonts: nothing is fetched at build time, and the site works offline
  font: false
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/_ext/rst_docstrings.py:RstDocstrings
            # Google-style sections (Args:, Returns:); some entries name several parameters
            # on one line ("v_max, a_max: ..."), which the parser cannot split: they render as
            # text, so its warnings about them are off
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true

nav:
  - Home: index.md
  - Environments: environments.md
  - Planners and executors: planners.md
  - Whole-room mission: room.md
  - Experiments and config: experiments.md
  - Benchmarks: benchmarks.md
  - Findings: findings.md
  - PPO and the speed shield: ppo.md
  - Design contract: design.md
  - API reference:
      - Environments and simulation: api/env.md
      - Maps: api/maps.md
      - Planners: api/planners.md
      - Execution: api/execution.md
      - Learners: api/learners.md
      - Room mission: api/room.md
      - Experiments: api/experiments.md

# every broken link or anchor is a warning, so `mkdocs build --strict` fails on it
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
