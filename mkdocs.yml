site_name: floesim
site_description: Discrete-element sea-ice model with polygonal floes whose shapes evolve (SubZero)
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
markdown_extensions:
  - attr_list
  - tables
  - toc:
      permalink: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Running: guide/running.md
      - Configuration and scenes: guide/configuration.md
      - Output: guide/output.md
      - Analysis, pictures, Python API: guide/analysis.md
      - Configuration reference: reference/configuration.md
  - Physics:
      - The model: physics/model.md
      - Contacts: physics/contacts.md
      - Processes: physics/processes.md
      - Decisions: physics/decisions.md
      - Exact mechanics: mechanics.md
      - Merges and shape fixes: merges.md
      - Time stepping: stepping.md
      - "Note: the closed Mohr-Coulomb cone": notes/compression_runaway.md
  - Experiments:
      - The paper's experiments: experiments.md
      - Figures on the paper's axes: figures.md
  - Benchmarks: benchmarks.md
  - Developer guide:
      - Architecture: developer/architecture.md
      - Writing a plugin or criterion: developer/plugins.md
      - Kernel conventions: developer/kernels.md
      - Testing: testing.md
      - Releasing: developer/releasing.md
