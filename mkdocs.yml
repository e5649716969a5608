# The docs site: `pip install ".[docs]"`, then `mkdocs serve` (or `mkdocs build --strict`,
# as .ci/run does, into site/).
site_name: gacar
site_description: Evolve neural-network drivers with a genetic algorithm on procedurally generated roads
docs_dir: docs
site_dir: site
strict: true
# Every link and its anchor must resolve (strict turns these warnings into errors).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - toc.follow

nav:
  - Home: index.md
  - Quick start: quickstart.md
  - Concepts and glossary: concepts.md
  - Commands:
      - gacar train: commands/train.md
      - gacar test: commands/test.md
      - gacar replay: commands/replay.md
      - gacar terrain: commands/terrain.md
      - gacar plot: commands/plot.md
      - gacar formats: commands/formats.md
      - gacar watch: commands/watch.md
      - Output files and overwriting: commands/outputs.md
  - Guides:
      - Training from Python: training.md
      - Search strategies (GA, CMA-ES, NEAT): strategies.md
      - "Ray: training past one machine": ray.md
      - Gymnasium environments: gymnasium.md
      - Roads with rules and road files: rules.md
      - The limit of a road and the planner: limit.md
      - The simulation: simulation.md
  - Reference:
      - Python API: api.md
      - File formats: formats.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Contributing: contributing.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      # RESULTS.md and BENCHMARKS.md are included from the repository root, not copied.
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [python]
          options:
            allow_inspection: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 3
            members_order: source
            docstring_style: google
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
