# The documentation site: `make docs` builds it into site/ (mkdocs build --strict).
#
# MkDocs + Material + mkdocstrings: the docstrings are Google style, so the API
# reference comes from them with no extra markup, and mkdocs-jupyter renders the
# notebooks with their outputs: executed at build time in the quick mode (CYBHAND_QUICK=1,
# set by docs/scripts/hooks.py), and cached by the notebook's text in .cache/mkdocs-jupyter/,
# so a build with no notebook changed runs none.
#
# Nothing is downloaded at build time. The reference pages (CLI, scenario keys,
# metrics, log columns, API) are generated from the code by docs/scripts/gen_reference.py
# at every build, and the notebooks and CHANGELOG.md are copied in by it, so neither is
# duplicated under docs/.
site_name: cybhand-drake
site_description: A Drake systems model of the CYBHAND neural multi-finger hand controller
docs_dir: docs
strict: true
# The site works where it is opened, site/index.html over file:// included: every link names
# its page's file (not a folder a browser would list), and no page loads a script or a style
# sheet from the network. Search works there too: Material's offline plugin inlines the
# index into search/search_index.js, and its worker runs in an iframe through the
# iframe-worker shim, kept in docs/assets/javascripts/ (the plugin would link it from a CDN).
use_directory_urls: false

extra:
  polyfills:
    - assets/javascripts/iframe-worker-shim.js

# Not in the site: the generator scripts. Other files under docs/ that are not pages
# (figures, results/data/*.json) are copied as they are, so pages can show or link to them.
hooks:
  - docs/scripts/hooks.py

exclude_docs: |
  /scripts/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false  # the system's fonts: no font service at view time
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - navigation.footer
    - search.suggest
    - search.highlight
    - content.code.copy
    - toc.follow
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

plugins:
  - search
  - offline
  - gen-files:
      scripts:
        - docs/scripts/gen_reference.py
  - literate-nav:
      nav_file: SUMMARY.md
  - section-index
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: true
      allow_errors: false  # a cell that raises fails the build
      include_source: true
      cache: true
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # griffe_sphinx: the `#:` comments above module constants are their docstrings;
            # griffe_roles: the template systems' docstrings (read at run time), and the
            # docstrings' Sphinx roles (:func:`…`) as cross-references.
            extensions:
              - griffe_sphinx
              - docs/scripts/griffe_roles.py:TemplateSystems
              - docs/scripts/griffe_roles.py:SphinxRoles
            docstring_style: google
            show_source: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 1
            signature_crossrefs: true

markdown_extensions:
  - abbr
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - How-to:
      - A trajectory of your own: howto/trajectory.md
      - Another object: howto/object.md
      - Sensors and actuators: howto/sensors-actuators.md
      - Another hand: howto/hand.md
      - A study of many runs: howto/study.md
      - Studies on a cluster: howto/cluster.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario keys: reference/scenario.md
      - Metrics: reference/metrics.md
      - Log columns: reference/logs.md
      - Drake systems: reference/systems.md
      - Python API: reference/api/
  - Results:
      - Reproducing the paper: results/reproduction.md
      - Realism: results/realism.md
      - The grasp, planned and held: results/grasp.md
      - Calibration: calibration.md
      - Studies: results/studies.md
      - Faults: results/faults.md
      - Failing loudly: results/reliability.md
      - Costs: results/costs.md
  - Notebooks:
      - Reproduce the paper: notebooks/01_reproduce_the_paper.ipynb
      - Build your own diagram: notebooks/02_build_your_own_diagram.ipynb
      - Linearise and analyse: notebooks/03_linearise_and_analyse.ipynb
      - Studies: notebooks/04_studies.ipynb
  - Changelog: changelog.md
