site_name: sb3-continuing
site_description: Soft Actor-Critic without episode terminations and without time-based embodiment resets, for Stable-Baselines3
docs_dir: docs
site_dir: site
strict: true
# The griffe extension below is build code, not a page.
exclude_docs: |
  _ext/
theme:
  name: material
  # System fonts: the default (Roboto) comes from Google Fonts, and the site must work offline.
  font: false
  features:
    - content.code.copy
    - navigation.sections
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  # $…$ and $$…$$ become arithmatex spans and divs, rendered to MathML at build time by
  # docs/_ext/offline.py (no MathJax, no CDN).
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences
extra_css:
  - css/math.css
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/_ext/griffe_rst.py:SphinxToMarkdown
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
hooks:
  - docs/_ext/hooks.py
  - docs/_ext/offline.py
nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Concepts:
      - Architecture: architecture.md
      - Continuing SAC: continuing_sac.md
      - Interventions: interventions.md
      - Tasks and resets: tasks.md
      - Experiments and tuning: experiments.md
      - Sweeps on many machines: sweeps.md
      - Checkpoints and resume: long_runs.md
      - Speed and memory: speed.md
      - Many agents in one process: population.md
      - Analysis plan of the verdicts: analysis_plan.md
  - Results and history:
      - "Reproduction: the tables of each claim": reproduction_tables.md
      - "History: speed": history/speed.md
      - "History: populations": history/populations.md
      - "History: reproduction": history/reproduction.md
  - API reference:
      - sb3_continuing: api/sb3_continuing.md
      - wrappers: api/wrappers.md
