# The documentation site: `pip install '.[docs]' && mkdocs build --strict` (offline; about 2 min on 2
# shared cores with numba's cache warm: the tutorials' code runs during the build). Output in site/.
site_name: softrigid
site_description: Modelling and design of soft-rigid tendon-driven grippers with screw theory
docs_dir: docs
site_dir: site
strict: true
# pages as page.html (not page/index.html): the site also works opened from disk (file://)
use_directory_urls: false

theme:
  name: material
  font: false          # no Google Fonts: the build and the site stay offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

hooks:
  - docs/hooks.py

plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_if_no_docstring: true
            show_signature_annotations: false
            members_order: source
            heading_level: 2
            docstring_style: google
            docstring_options:
              # the code's docstrings are read as written (some list several parameters on one line)
              warn_unknown_params: false
              warn_missing_types: false
              warnings: false
            filters: ["!^_"]
            show_submodules: false

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - mkdocs-click
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Getting started: index.md
  - Tutorials:
      - 1. Describe a gripper and close it: tutorials/close.md
      - 2. Grasp an object and pull it: tutorials/grasp.md
      - 3. The paper's Section III: tutorials/paper.md
      - 4. Design joints for a behaviour: tutorials/design.md
      - 5. Explore a design space: tutorials/explore.md
      - 6. Calibrate against measurements: tutorials/calibrate.md
      - 7. The 3D viewer and exports: tutorials/view-export.md
  - Guides:
      - Calibration and catalogues: calibration.md
      - Exports (STL, 3MF, MJCF): export.md
      - The 3D viewer: view.md
      - The YCB gallery (Fig. 6): gallery.md
  - Reference:
      - Design file: design-file.md
      - Scene file: scene-file.md
      - Space file: space-file.md
      - Target file: reference/target-file.md
      - Catalogue file: reference/catalogue-file.md
      - Measurement files: reference/measurements-file.md
      - Commands: reference/cli.md
      - Exit codes and JSON: reference/output.md
      - Python API:
          - softrigid.se3: reference/api/se3.md
          - softrigid.geometry: reference/api/geometry.md
          - softrigid.model: reference/api/model.md
          - softrigid.mechanics: reference/api/mechanics.md
          - softrigid.contact: reference/api/contact.md
          - softrigid.analysis: reference/api/analysis.md
          - softrigid.design: reference/api/design.md
          - softrigid.io: reference/api/io.md
          - softrigid.export: reference/api/export.md
          - softrigid.app: reference/api/app.md
          - softrigid.errors: reference/api/errors.md
  - Theory and validation:
      - The model: model.md
      - Contact and friction: theory/contact.md
      - Contact solver lab book: resist.md
      - Validation: theory/validation.md
      - Benchmarks: theory/benchmarks.md
  - Changelog: changelog.md

# the build's own code, not pages
exclude_docs: |
  hooks.py
  _site.py
  __pycache__/
