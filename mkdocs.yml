# The SwarmPaint documentation site: `.venv/bin/mkdocs build --strict` writes it into site/,
# `.venv/bin/mkdocs serve` shows it at http://127.0.0.1:8000/ while you edit docs/.
site_name: SwarmPaint
site_description: Fly a drone swarm with bare-hand gestures in front of a webcam.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false # no web fonts: the site is built and read offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/weather-night
        name: dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/weather-sunny
        name: light mode

plugins:
  - search

hooks:
  - scripts/mkdocs_hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

validation: # every problem is a warning, and --strict turns warnings into a failed build
  nav:
    omitted_files: warn # a page in docs/ that the nav below does not list
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using SwarmPaint:
      - Flying by hand: flying-by-hand.md
      - Gestures: gestures.md
      - Operator screen: operator-screen.md
      - Configuration: configuration.md
      - Flying real Crazyflies: crazyflie.md
      - Several machines: several-machines.md
      - Recordings: recordings.md
      - Running a user study: user-study.md
      - Study report and statistics: study-report.md
      - Show files: show-files.md
      - Light shows at scale: light-shows.md
  - How it works:
      - Hand tracking: hand-tracking.md
      - Trajectory processing: trajectory.md
      - Swarm control: swarm-control.md
      - Simulator and fleet: simulator-and-fleet.md
  - Safety and reliability:
      - Safety: safety.md
      - Session safety: session-safety.md
      - Security: security.md
      - Files and errors: files-and-errors.md
  - Measured figures: measured-figures.md
  - Development: development.md
  - Licence and third-party data: licence-and-data.md
