# The documentation site: `mkdocs serve` (http://127.0.0.1:8000) or `mkdocs build` (into site/, gitignored).
# docs/results/ is generated from reports/ by `python -m pipelines.docs_pages` (the dvc stage docs_results).
site_name: surgforce
site_description: Datasets, training and experiment tracking for force and safety signals in robot-assisted surgery
docs_dir: docs
site_dir: site
strict: true          # every warning fails the build (tests/repo/test_docs_site.py builds it)
validation:           # a broken link or anchor, a page left out of the nav, an absolute link: warnings, so errors
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
exclude_docs: |
  results.yaml
nav:
  - Home: index.md
  - Running things: running.md
  - Bring your own recordings: importing.md
  - Beyond one machine: scale-out.md
  - Benchmarks: benchmarks.md
  - Families:
      - Scleral: families/scleral.md
      - Perforation: families/perforation.md
      - Palpation: families/palpation.md
      - Suture: families/suture.md
      - Endovascular: families/endovascular.md
  - Results:
      - results/index.md
      - Scleral: results/scleral.md
      - Perforation: results/perforation.md
      - Palpation: results/palpation.md
      - Suture: results/suture.md
      - Endovascular: results/endovascular.md
  - Adding a family: adding-a-family.md
  - Architecture: architecture.md
