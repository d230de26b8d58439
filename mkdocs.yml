site_name: abslab
site_description: Antilock-braking (wheel-slip) control in Python
repo_url: https://github.com/abslab/abslab
docs_dir: docs
site_dir: site
strict: true
hooks:
  - scripts/mkdocs_hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      primary: indigo
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - scripts/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Guides:
      - Plants, actuators and sensors: guide/plants.md
      - Friction and roads: guide/roads.md
      - Controllers: guide/controllers.md
      - The paper's study: guide/paper-study.md
      - Standard tests and compare: standard-tests.md
      - Batch runs: guide/batch.md
      - Studies and tuning: study.md
      - "Export: FLL and FIS": export-fuzzy.md
      - "Export: C": export-c.md
      - "Export: FMU": export-fmu.md
      - Gymnasium environments: gym.md
      - Guarantees on bad input: robustness.md
      - Chattering: chattering.md
      - The estimated reference: estimator_eval.md
      - "Production ABS: sensing, valves, rule-based": production.md
      - "Production ABS: the comparison": production-results.md
      - "The car (two-track vehicle)": vehicle.md
      - "The car against CommonRoad": vehicle-validation.md
      - "The car's tests: every controller": vehicle-results.md
  - The paper: paper.md
  - Architecture: architecture.md
  - "Benchmarks: speed and its history": benchmarks.md
  - Examples:
      - gallery/index.md
      - A controller of your own: gallery/custom_controller.md
      - A friction curve of your own: gallery/friction_curve.md
      - A Monte-Carlo study: gallery/monte_carlo.md
      - Train and export the network: gallery/train_export.md
  - API reference:
      - api/index.md
      - Simulation: api/simulation.md
      - Plants and sensors: api/plants.md
      - Friction and roads: api/roads.md
      - Controllers and learning: api/controllers.md
      - Metrics: api/metrics.md
      - Batches, studies, tuning: api/studies.md
      - Export, Gymnasium, reports: api/export.md
exclude_docs: |
  examples/
