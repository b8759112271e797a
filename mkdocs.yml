# The documentation site: the pages of docs/ and an API reference generated from the docstrings
# (mkdocstrings, docs/reference/). Build: pip install -e ".[docs]" && mkdocs build --strict (or mkdocs serve).
site_name: soarobot
site_description: Spatial Operator Algebra models of serial robots, validated against Pinocchio and MuJoCo
docs_dir: docs
strict: true
# Some pages link to files of the repository outside docs/ (a model's README, a benchmark's output), for
# reading on the forge: the site cannot hold them, so those links are notes, not warnings;
# tests/test_api_reference.py checks that every relative link of docs/ names a file that exists.
validation:
  links:
    not_found: info
theme:
  name: material
  features:
    - navigation.sections
    - search.suggest
hooks:
  - scripts/mkdocs_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings are plain prose (Markdown with reST-style ``code`` and :func: roles), not
            # Google or NumPy sections: they are rendered as they are written (scripts/mkdocs_hooks.py drops the roles).
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: true
nav:
  - Home: index.md
  - Guides:
      - Command line: command-line.md
      - Python API: python-api.md
      - Your own robot: tutorial-own-robot.md
      - Writing a controller: writing-a-controller.md
      - Robot descriptions: robot-descriptions.md
      - URDF compatibility: urdf-compatibility.md
      - Identification: identification.md
      - Sweeps: sweep.md
      - Disturbances: disturbances.md
      - Uncertainty: uncertainty.md
      - Reliability: reliability.md
      - Trees and two arms: trees.md
  - Design:
      - Architecture: architecture.md
      - Conventions: conventions.md
      - Theory to code: theory-to-code.md
      - The gain rule: gain-rule.md
      - IRB 6620 model: model-irb6620.md
      - Performance: performance.md
      - Sweep benchmark: sweep-benchmark.md
  - API reference:
      - Index: reference/index.md
      - foundation: reference/foundation.md
      - model: reference/model.md
      - recursions: reference/recursions.md
      - control: reference/control.md
      - plant: reference/plant.md
      - simulation: reference/simulation.md
      - study: reference/study.md
      - sweep: reference/sweep.md
      - identification: reference/identification.md
      - render: reference/render.md
      - bench: reference/bench.md
