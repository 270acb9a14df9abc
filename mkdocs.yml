# The documentation site. Build it with `bash scripts/docs.sh` (not `mkdocs build` alone):
# the script assembles the pages from docs/, README.md, CHANGELOG.md and the generated
# reference pages into out/docs-src/, then builds out/site/ with `mkdocs build --strict`.
site_name: debunch
site_description: A fast, exactly specified bus-bunching control simulator with holding, signal priority and cruise speed
docs_dir: out/docs-src
site_dir: out/site
use_directory_urls: false   # the site opens from the file system (file://.../index.html)
strict: true

theme:
  name: material
  font: false               # no web fonts: the site is read offline too
  palette:
    primary: indigo
    accent: indigo
  features:
    - navigation.sections
    - navigation.top
    - toc.integrate         # the contents in the left column: wide tables get the room
    - search.highlight

extra_css:
  - stylesheets/extra.css

plugins:
  - search

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guides:
      - Reproducing the paper: reproduce.md
      - Your own line from GTFS: gtfs.md
      - Passengers: riders.md
      - Learning and drl-robust: learning.md
      - Benchmark and robustness: benchmark.md
      - Sweeps and MPI: scaling.md
      - SUMO: sumo.md
      - Live advice (serve): serve.md
      - Python: python.md
      - Generated lines: scenario-random.md
  - Reference:
      - The model: model.md
      - The RMS e, d frontier: frontier.md
      - Commands: reference/commands.md
      - Scenario files: reference/scenario-files.md
      - Python API: reference/python-api.md
      - Architecture: architecture.md
  - Changelog: changelog.md
