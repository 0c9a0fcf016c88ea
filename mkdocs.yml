# The docs as a site: `pip install -e ".[docs]" && mkdocs serve` (or `mkdocs build --strict`,
# as .ci/run does). The pages are docs/*.md; the API pages render the docstrings (sphinx
# style, read statically by griffe: nothing is imported).
site_name: Schönflies FTC
site_description: A Gymnasium benchmark for fault-tolerant control of a Schönflies parallel robot
docs_dir: docs

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - The robot and the paper:
      - Geometry: geometry.md
      - The plant: model.md
      - The paper: paper.md
      - The reference trajectory: trajectory.md
  - Controllers: controllers.md
  - Environment and RL:
      - The environment: environment.md
      - Residual RL: rl.md
  - Benchmark:
      - The benchmark: benchmark.md
      - The web report: report.md
      - Your own controller: own-controller.md
      - The engine's records: records.md
  - Plant fidelity and cross-checks:
      - Fidelity: fidelity.md
      - FDI calibration: fdi-calibration.md
      - MuJoCo yardstick: mujoco.md
  - Scale-out and reproducibility:
      - Scale-out: scale-out.md
      - Reproducibility: reproducibility.md
  - Architecture: architecture.md
  - API:
      - schonflies_env: api/schonflies_env.md
      - controllers: api/controllers.md
      - baselines.engine: api/engine.md

# Strict builds fail on every kind of broken reference, not only on missing pages.
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            filters: public
