site_name: flexarm_sym
site_description: >-
  CasADi symbolic design, simulation and C code generation for the adaptive fuzzy
  command-filtered control of a flexible-joint arm (Zhao, Chang & Wu, Appl. Sci. 2023)
docs_dir: docs
exclude_docs: |
  griffe_roles.py
  hooks/
  figures/examples/*.md
strict: true

theme:
  name: material
  # the system fonts: the theme's default loads Google Fonts on every page, and the site works offline
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  # equations: $...$ inline, $$...$$ displayed, typeset in the browser by the bundled KaTeX
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      # the repository's root first: docs/simulation.md includes scripts/status_check.md
      base_path: [".", "docs"]
      check_paths: true

# KaTeX and the offline search's iframe-worker shim are copied into the site at build time
# (docs/hooks/katex.py: pinned npm packages); nothing is loaded from a CDN
hooks:
  - docs/hooks/katex.py
extra:
  polyfills:
    - assets/iframe-worker/shim.js
extra_css:
  - assets/katex/katex.min.css
  - stylesheets/katex-layout.css
extra_javascript:
  - assets/katex/katex.min.js
  - javascripts/katex-init.js

plugins:
  - search
  # the site opens from the file system too (no directory URLs, search without a web worker)
  - offline
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            # the docstrings' Sphinx roles (:func:`name`) as cross-references
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            filters: ["!^_"]

nav:
  - Home: index.md
  - The control law: control_law.md
  - Presets: presets.md
  - The deployable design: deployable.md
  - Examples: examples.md
  - Simulation: simulation.md
  - Stability: stability.md
  - C code: c_code.md
  - Monte Carlo: montecarlo.md
  - Speed: speed.md
  - Command line: cli.md
  - Bad input, answered: bad_input.md
  - Settings reference: settings.md
  - The model in code: model.md
  - How the code is checked: testing.md
  - Architecture: architecture.md
  - How to:
      - Simulate and sweep: howto/simulate_and_sweep.md
      - Check the stability constants: howto/stability_constants.md
      - Regenerate and validate the C code: howto/regenerate_c.md
  - API reference:
      - Overview: api/index.md
      - Top level (settings and foundations): api/top_level.md
      - model: api/model.md
      - simulation: api/simulation.md
      - analysis: api/analysis.md
      - codegen: api/codegen.md
      - report: api/report.md
