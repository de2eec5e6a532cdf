# The documentation site: `make docs` builds it into site/ (warnings are errors).
site_name: filvtk
site_description: Stiffness-free simulation of 3-D filaments, with VTK, ParaView and PyVista
docs_dir: docs
site_dir: site
strict: true
theme:
  name: readthedocs
  navigation_depth: 3
nav:
  - Home: index.md
  - Using filvtk:
      - Scene keys: scenes.md
      - The Kirchhoff rod: rod.md
      - Effects: effects.md
      - ParaView: paraview.md
      - Notebooks: notebooks.md
      - Parameter sweeps: sweeps.md
      - The user contract: interface.md
  - How far it holds:
      - Accuracy: accuracy.md
      - Stability: stability.md
      - Performance: performance.md
  - Inside filvtk:
      - Theory: theory.md
      - Design: design.md
      - Extending: extending.md
  - API reference:
      - Overview: api/index.md
      - Scenes: api/scene.md
      - Simulation: api/simulation.md
      - Frames and meshes: api/frame.md
      - Events: api/events.md
      - Models and effects: api/parts.md
      - Output: api/output.md
      - Pictures and movies: api/render.md
      - Errors: api/errors.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            extensions: [scripts/griffe_filvtk.py:FilvtkDocstrings]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
