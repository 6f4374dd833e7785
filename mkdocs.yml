# The docs site: `bash scripts/docs` (mkdocs build --strict into site/). The README and
# BENCHMARKS.md are its home and benchmarks pages and the Rust API is cargo doc's output,
# all brought in by docs/hooks/site.py, so every page has one source.
site_name: pneumarm
site_description: Control and simulation of robot arms driven by pneumatic artificial muscles and motors
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks/site.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            extensions:
              - docs/hooks/doctests.py:DoctestFences
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_if_no_docstring: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            docstring_style: null
            show_signature_annotations: true
nav:
  - Home: index.md
  - Guides:
      - Describing your own arm: describing-an-arm.md
      - Identifying your arm: identification.md
      - The scorecard: scorecard.md
      - Control options: options.md
      - Shipped gains: tuning.md
      - Safety: safety.md
      - Beyond one machine: cluster.md
      - The C interface: c-api.md
  - Design: design.md
  - Testing: testing.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Python: api/python.md
      - Rust core: api/rust.md
