# The documentation site: `pip install -e ".[docs]"`, then `mkdocs build --strict` (site/)
# or `mkdocs serve`.  The build executes the notebooks (at their CI sizes) and runs the
# command line to draw the physics page's figures: a few minutes on two cores.
site_name: jaxbrach
site_description: Collisionless periodic brachiation gaits of planar ape models, by differentiable shooting in JAX
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks/
watch:
  - jaxbrach
  - notebooks

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      primary: teal
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: teal
      toggle:
        icon: material/brightness-4
        name: Light mode

hooks:
  - docs/hooks/notebooks.py
  - docs/hooks/figures.py
  - docs/hooks/cli.py
  - docs/hooks/reference.py

plugins:
  - search
  - mkdocs-jupyter:
      execute: !ENV [JAXBRACH_DOCS_EXECUTE, true]
      allow_errors: false
      include_source: true
      cache: false
      ignore_h1_titles: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/griffe_equinox.py:EquinoxModules
            docstring_style: google
            docstring_options:
              ignore_init_summary: true
              warn_unknown_params: false
              warn_missing_types: false
              returns_multiple_items: false
              returns_named_value: true
            docstring_section_style: table
            heading_level: 2
            show_root_heading: true
            show_root_full_path: true
            show_root_toc_entry: true
            show_source: false
            show_bases: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            summary: false

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The physics: physics.md
  - Published gaits: published-gaits.md
  - How-to guides:
      - A model of your own: guides/own-model.md
      - Follow a family: guides/continue.md
      - Carry a gait to a richer model: guides/homotopy.md
      - Is a gait stable?: guides/stability.md
      - Which arms brachiate like a gibbon?: guides/parameter-study.md
      - A big search on a GPU or a cluster: guides/big-search.md
      - Read and write solution files: guides/files.md
  - Notebooks:
      - notebooks/01_tour.ipynb
      - notebooks/02_two_link_search.ipynb
      - notebooks/03_ricochet_side_by_side.ipynb
      - notebooks/04_build_your_own.ipynb
      - notebooks/05_homotopy.ipynb
      - notebooks/06_stability.ipynb
  - Command line:
      - cli.md
      - JSON output: json.md
  - API reference:
      - reference/index.md
      - Models: reference/model.md
      - Integration: reference/hybrid.md
      - Gaits and shooting: reference/gait.md
      - Solving: reference/solver.md
      - The whole stride: reference/stride.md
      - Judging a gait: reference/judge.md
      - Stability: reference/stability.md
      - Without assumed symmetry: reference/asymmetric.md
      - Continuation: reference/continuation.md
      - Search: reference/searcher.md
      - Files: reference/files.md
      - Pictures: reference/viz.md
      - Infrastructure: reference/infra.md
  - Architecture: architecture.md
  - Library workarounds: compat.md
  - Benchmarks: benchmarks.md

validation:
  anchors: warn
