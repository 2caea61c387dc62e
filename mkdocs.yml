site_name: jaxgear
site_description: Differentiable helical-gear dynamics on JAX
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

nav:
  - Home: index.md
  - Installation: installation.md
  - Mesh stiffness: mesh_stiffness.md
  - Transmission error: transmission_error.md
  - Dynamic model: model.md
  - Gear trains: gear_trains.md
  - Planetary stages: planetary.md
  - Faulty teeth: faults.md
  - Fault diagnosis signals: diagnostics.md
  - Solving in time: solving.md
  - Analysing a response: analysis.md
  - Sweeps: sweeps.md
  - Run-ups and order maps: runup.md
  - Continuation: continuation.md
  - Harmonic balance: harmonic_balance.md
  - Multistability: multistability.md
  - Design optimisation: design.md
  - Calibration: calibration.md
  - Command line: cli.md
  - Architecture: architecture.md
  - Reliability: reliability.md
  - Benchmarks: benchmarks.md
  - Notebooks:
      - About the notebooks: notebooks/index.md
      - 01 Mesh stiffness: notebooks/01_mesh_stiffness.ipynb
      - 02 Time response: notebooks/02_time_response.ipynb
      - 03 Bifurcation diagrams: notebooks/03_bifurcation.ipynb
      - 04 Design optimisation: notebooks/04_design_optimisation.ipynb
      - 05 Gear train: notebooks/05_gear_train.ipynb
      - 06 Faults and modifications: notebooks/06_faults_and_modifications.ipynb
      - 07 Run-up: notebooks/07_run_up.ipynb
      - 08 Continuation: notebooks/08_continuation.ipynb
      - 10 Harmonic balance: notebooks/10_harmonic_balance.ipynb
      - 11 Planetary stage: notebooks/11_planetary_stage.ipynb
  - API reference:
      - Geometry: api/geometry.md
      - Mesh stiffness: api/stiffness.md
      - Transmission error: api/transmission_error.md
      - Dynamics: api/dynamics.md
      - Gear trains: api/trains.md
      - Planetary stages: api/planetary.md
      - Faulty and modified teeth: api/faults.md
      - Fault diagnosis signals: api/diagnostics.md
      - Sweeps, periodic orbits and design: api/design.md
      - Run-ups: api/runup.md
      - Continuation: api/continuation.md
      - Multistability: api/multistability.md
      - Calibration and gear bodies: api/calibration.md
      - Configuration and CLI: api/config.md

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocs-jupyter:
      # Stored runs (scripts/render_notebooks.py): rendered as they are, never executed here.
      include: ["notebooks/*.ipynb"]
      execute: false
      include_source: false
      cache: false  # no .cache/ in the work tree; converting the stored runs takes seconds
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            heading_level: 3
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            separate_signature: true
            show_signature_annotations: true
