site_name: ubotorch
site_description: Unscented Bayesian Optimization in PyTorch, for safe robot grasps under input noise
docs_dir: docs
site_dir: site
strict: true

# Broken links and anchors fail the strict build.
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
  palette:
    primary: indigo

# docs/tutorials and docs/results are links to the repository's folders: the notebooks are
# rendered with their committed outputs, the study pages with their figures; the run files and
# the raw tables stay out of the site.
exclude_docs: |
  /results/*/*
  !/results/*/README.md
  !/results/*/*.png
  /tutorials/plugins/

plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # The docstrings document parameters in groups ("lower, upper: ...") and give their
            # types in the signatures.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

extra_javascript:
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Concepts: concepts.md
  - The grasp stack:
      - Overview: grasp_stack.md
      # Every page under docs/ must be in this nav (the strict build fails otherwise): the pages
      # of the grasp checks and options go here, one line each, once they exist.
      - Lift and shake: lift_and_shake.md
      - Hold margin: hold_margin.md
      - The boundary option: boundary.md
  - Plug-ins: plugins.md
  - Tutorials:
      - The unscented transform: tutorials/01_unscented_transform.ipynb
      - UBO against BO: tutorials/02_ubo_vs_bo.ipynb
      - A custom acquisition: tutorials/03_custom_acquisition.ipynb
      - Safe grasping: tutorials/04_safe_grasping.ipynb
      - UBO in BoTorch: tutorials/05_ubo_in_botorch.ipynb
  - Studies:
      - Overview: studies.md
      - Synthetic functions: results/synthetic/README.md
      - Robot grasps: results/grasp/README.md
      - Beyond the paper: results/grasp_beyond/README.md
      - Physical pose noise: results/grasp_physical/README.md
      - Robust BO compared: results/robust/README.md
      - Robust BO where the noise lands: results/robust_extend/README.md
      - Robust BO, 6-D grasps where the noise lands: results/robust_grasp_extend/README.md
      - Integration rules: results/robust_rules/README.md
      - Lift and shake, two engines: results/lift_and_shake/README.md
      - Grasps that hold: results/grasp_hold/README.md
      - Grasps that hold, on a placement rule: results/grasp_hold_rule/README.md
      - Departures from the paper: results/ablations/README.md
      - Grasp landscapes: results/quality_maps/README.md
      - Performance: results/benchmarks/README.md
  - API:
      - ubotorch: api/ubotorch.md
      - ubotorch.botorch: api/botorch.md
      - kinematics: api/kinematics.md
      - simulators: api/simulators.md
  - Engineering notes:
      - The experiments package: experiments.md
      - Run records and the job's noise: notes/run_records.md
      - Speed of the loop: notes/performance.md
      - BoTorch's n_w = 32 runs, memory and the allocator: notes/memory.md
      - qNEI's kernel, evaluated lazily: notes/lazy_qnei.md
      - Reproducibility: notes/reproducibility.md
      - Where the two engines disagree: notes/engine_disagreements.md
