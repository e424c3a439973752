site_name: uav-ugv-cosim
site_description: Zenoh-connected UAV-UGV co-simulation for dynamic obstacle avoidance with helper-drone tracks
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
hooks:
  - docs/_hooks/reference.py
exclude_docs: |
  _hooks/
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Guide:
      - Quickstart: guide/quickstart.md
      - Scenario files: guide/scenarios.md
      - Scenario reference: guide/scenario-reference.md
      - Scenario gallery: scenarios.md
      - Commands: guide/commands.md
      - Command and exit-code reference: guide/cli-reference.md
      - Processes and keys: guide/processes.md
      - The drone's map and r_ca: guide/drone-map.md
      - Real vehicles and ground stations: guide/real-vehicles.md
      - Recording and viewing: guide/recording.md
      - Security: security.md
      - Tuning and Gymnasium: tuning.md
      - The robot's own sensor: guide/onboard.md
      - A fleet, in-process: guide/fleet.md
      - ROS 2: ros2.md
      - Extending:
          - extending/index.md
          - Add a planner: extending/planners.md
          - Add a sensor: extending/sensors.md
          - Add a link fault: extending/link-faults.md
  - Results:
      - results/index.md
      - Fig. 5: results/fig5/index.md
      - Fig. 5 with the tracker: results/fig5-tracker/index.md
      - The rover on Fig. 5: results/rover-fig5/index.md
      - Case-2 escape: results/case2-away/index.md
      - Ideal vs tracker: results/perception/index.md
      - Track input: results/track-input/index.md
      - Latency, detection, rate: results/sensor-degradation/index.md
      - Onboard sensor and fusion: results/onboard/index.md
      - Links: results/links/index.md
      - Planners, paper scenario: results/planners-paper/index.md
      - Planners, rover: results/planners-rover/index.md
      - Planners, random layouts: results/planners-random/index.md
      - Planners, 20 x 20 m: results/planners-20x20/index.md
      - The random-terrain grid: results/terrain-grid/index.md
      - The global path against the shortest path: results/global-path/index.md
      - The rover with latency: results/rover-latency/index.md
      - Choosing d_sz: results/safe-zone-study/index.md
      - Tuning: results/tune-study/index.md
      - Scaling: results/scaling/index.md
      - Performance: results/performance/index.md
      - Performance 2, the sampling planner: results/performance-2/index.md
      - Performance 3, the sampling planner and the tracker: results/performance-3/index.md
      - Performance 4, the tracker's frame compiled: results/performance-4/index.md
      - Performance 5, the rest of the tracker sweep's frame: results/performance-5/index.md
      - Performance 6, the tracker's frame in fewer calls: results/performance-6/index.md
      - Performance 7, the lockstep stack on Unix sockets: results/performance-7/index.md
      - Performance 8, one truth table a frame: results/performance-8/index.md
      - Terrain speed, the same episodes: results/terrain-speed/index.md
      - The lockstep loop, pass by pass: results/lockstep-passes/index.md
      - Performance per commit (asv): results/asv/index.md
      - An episode: results/episode/index.md
      - The ROS 2 bridge: results/ros2-bridge/index.md
      - Launcher memory: results/launcher-memory/index.md
      - The drone's map: results/drone-map/index.md
      - A fleet of five: results/fleet/index.md
      - A fleet as processes, frames/s: results/fleet-rate/index.md
  - Developers:
      - Design: design.md
      - Style: style.md
      - The paper as implemented: paper.md
      - Stack notes: stack-notes.md
      - How to extend (planners): planners.md
      - The sampling planner: sampling.md
      - Experiments: experiments.md
      - Performance notes: performance.md
      - Performance per commit (asv): performance-tracking.md
