# MAP1_N1: MAP1 with (N+1) x (N+1) = 6 x 6 blocks (the transfer study's test
# floor): same block grid, stations and density, so 29 pods and 7 free cells
# per block (3480 pods); blocks are deeper, so more targets are buried.
name: MAP1_N1
description: MAP1 with 6x6 blocks
cell_m: 1.2
robots: 300
# ESC tuning ranges (docs/esc.md "Tuning ranges"), from the planner's plans
# on this floor's block states and the floor's queues, not from throughput:
#   python -m fc_harness.tuning_ranges --map MAP1_N1 --rho 2 --every 5 --samples 3000 --out docs/ranges/
tuning: {gamma: [0.5, 5.5], rho: [0.5, 4.6]}
floor: {width_cells: 98, height_cells: 83}
blocks:
  size_cells: 6
  rows: 10
  cols: 12
  origin_cells: [2, 3]
  lane_cells: 2
  storage_density: 0.8
stations:
  nominal_queue: 4
  queue_cells: 4
  pick_time_s: 12.0
  pick_cv: 0.5
  list:
    - {id: S00, position: [2, 0]}
    - {id: S01, position: [8, 0]}
    - {id: S02, position: [14, 0]}
    - {id: S03, position: [21, 0]}
    - {id: S04, position: [27, 0]}
    - {id: S05, position: [33, 0]}
    - {id: S06, position: [39, 0]}
    - {id: S07, position: [45, 0]}
    - {id: S08, position: [52, 0]}
    - {id: S09, position: [58, 0]}
    - {id: S10, position: [64, 0]}
    - {id: S11, position: [70, 0]}
    - {id: S12, position: [76, 0]}
    - {id: S13, position: [83, 0]}
    - {id: S14, position: [89, 0]}
    - {id: S15, position: [95, 0]}
