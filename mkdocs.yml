site_name: lap-warp
site_description: Legged locomotion on MuJoCo Warp with latent action priors
docs_dir: docs
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
plugins:
  - search
  # The API page reads the docstrings from the source (static analysis: nothing is imported).
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 3
            docstring_style: google
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
# --strict turns every warning into an error: a broken link, a missing page or anchor fails the build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Training and configuration: training.md
  - Tasks: tasks.md
  - The tasks' MDPs: task-mdps.md
  - A task of your own: task-of-your-own.md
  - A robot of your own: robot-of-your-own.md
  - Rough terrain: terrain.md
  - The latent action prior and the style reward: latent-prior.md
  - Playing, exporting and sim-to-sim: play-export.md
  - Reproducing the paper: reproducing.md
  - Benchmarks: benchmarks.md
  - Results: results.md
  - The grid's full report: results/report.md
  - API reference: api.md
  - Changelog: changelog.md
