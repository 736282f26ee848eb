site_name: smcgen
site_description: Verified embedded C for sliding-mode control of robots from a DH table
docs_dir: docs
site_dir: build/site
strict: true
# the pages' tables rendered from the commands' JSON at build time (docs/data/)
hooks:
  - verify/doc_tables.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Firmware: firmware.md
  - MISRA compliance: misra.md
  - Verification: verification.md
  - Simulation: simulation.md
  - FMI tools: fmi.md
  - Identification: identification.md
  - Benchmarks: benchmarks.md
  - Design and mathematics: design.md
  - ETS-MARSE parameters: ets-marse-parameters.md
  - Extending: extending.md
  - API reference: api.md
  - Changelog: changelog.md
markdown_extensions:
  - tables
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          # the package maps smcgen.<stage> to the folder <stage>/ (pyproject's package-dir):
          # read from the sources, the stages are found by their folder names
          paths: [.]
          options:
            show_source: false
            docstring_style: sphinx
            show_root_heading: true
            heading_level: 2
