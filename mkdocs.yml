site_name: dsmc-codegen
site_description: Fixed-point and float C, and Verilog, for the discrete-time sliding mode controller of Xu (IET CTA 2013), proven against a Python reference
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
exclude_docs: |
  requirements.txt
hooks:
  - mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 3
            docstring_style: sphinx
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tuning: tuning.md
  - Fixed point: fixed-point.md
  - Verifying: verifying.md
  - Simulation: simulation.md
  - FPGA: fpga.md
  - Troubleshooting: troubleshooting.md
  - Reference:
      - Command line: reference/cli.md
      - Configuration file: reference/configuration.md
      - Python API: reference/api.md
  - The law: law.md
  - Architecture: architecture.md
  - Changelog: changelog.md
