# The documentation site: make docs (strict: a broken link, a missing page or a page
# left out of the navigation fails the build), make docs-serve (127.0.0.1:8000).
site_name: eyerobot
site_description: An open simulation and control stack for eye-surgery robots
docs_dir: docs
site_dir: build/site
strict: true
hooks:
  - tools/docs/hooks.py
theme:
  name: material
  features:
    - navigation.sections
    - search.highlight
plugins:
  - search
markdown_extensions:
  - tables
  - toc:
      permalink: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Trace a shape of your own: tutorials/trace-a-shape.md
      - Jog and correct by hand: tutorials/jog-by-hand.md
      - Record, replay and compare runs: tutorials/record-replay-compare.md
      - View a run in Lichtblick or Foxglove: tutorials/view-a-run.md
      - Compare the control laws: tutorials/compare-laws.md
      - Write your own control law: tutorials/write-a-control-law.md
  - Guides:
      - The node graph: guides/graph.md
      - Operating the graph: guides/operating.md
      - Control: guides/control.md
      - Comparing the control laws: guides/comparing-laws.md
      - Experiments from Python: guides/experiments.md
      - Parameter sweeps: guides/sweeps.md
      - The laws compared on the heart: compare.md
      - The simulator: guides/simulator.md
      - Physics: physics.md
      - The planner and shapes: guides/planner.md
      - Kinematics: guides/kinematics.md
      - Recording and inspecting runs: guides/recording.md
      - Reliability: guides/reliability.md
      - Security: security.md
      - Benchmarks: guides/benchmarks.md
      - Tests: guides/tests.md
  - Reference:
      - Parameters: reference/parameters.md
      - Topics and services: reference/graph.md
      - Command line tools: reference/tools.md
      - Messages and services: reference/messages.md
  - Architecture: architecture.md
  - Changelog: changelog.md
