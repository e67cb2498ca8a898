# The documentation site: `mkdocs serve` (live preview) or `mkdocs build --strict` (into site/).
# The gallery's scripts (examples/gallery/*.py) are executed at build time by docs/hooks/gallery.py;
# the API reference is generated from the docstrings by mkdocstrings (docs/api/*.md).
site_name: rfpt
site_description: Robust Fixed Point Transformation adaptive control with double compartment filtering
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks/gallery.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            # public names only: no private, no dunder (__post_init__), but __version__
            filters: ["!^_", "^__version__$"]
            show_if_no_docstring: true
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            heading_level: 1
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

validation:
  links:
    not_found: warn
    absolute_links: info
    unrecognized_links: info

nav:
  - Home: index.md
  - Guide:
      - Architecture: architecture.md
      - Conventions: conventions.md
      - Glossary: glossary.md
      - Scenario files: scenarios.md
      - Your own plant: plants.md
      - Analysis: analysis.md
      - DC motor: motor.md
      - Sweeps: sweeps.md
      - Comparison: comparison.md
      - Faults: faults.md
      - Guards: guards.md
      - Firmware: firmware.md
      - Controller as an FMU: fmu.md
      - Processor/hardware in the loop: pil.md
      - Serial protocol: protocol.md
      - Robots: robots.md
      - Trajectories: trajectories.md
      - From a log to a tuned controller: logs.md
      - Tuning (rfpt tune): tuning.md
      - Tuning page (rfpt app): app.md
      - Benchmarks: benchmarks.md
  # the hook fills this section with one page per examples/gallery/*.py script
  - Gallery: gallery/index.md
  - API reference:
      - api/index.md
      - rfpt.blocks: api/blocks.md
      - rfpt.controllers: api/controllers.md
      - rfpt.plants: api/plants.md
      - rfpt.sim: api/sim.md
      - rfpt.experiments: api/experiments.md
      - rfpt.analysis: api/analysis.md
      - rfpt.sweep: api/sweep.md
      - rfpt.compare: api/compare.md
      - rfpt.faults: api/faults.md
      - rfpt.export: api/export.md
      - rfpt.app: api/app.md
      - rfpt.tune: api/tune.md
      - rfpt.robots: api/robots.md
      - rfpt.trajectories: api/trajectories.md
      - rfpt.pil: api/pil.md
      - rfpt.calibrate: api/calibrate.md
      - rfpt.logs: api/logs.md
      - rfpt.identify: api/identify.md
