# MAP1: a small dense-storage floor for a few hundred robots (300 nominal).
# 12 x 10 blocks of 5 x 5 cells at density 0.8 (20 pods, 5 free cells each)
# = 2400 pods, 8 pods per robot; two-cell two-way lanes round every block;
# 16 pick stations along the south edge (~19 robots per station).
# 1.2 m cells: 103 m x 88 m.
name: MAP1
description: small floor, 300 robots, 16 south-edge stations
cell_m: 1.2
robots: 300
# ESC tuning ranges (docs/esc.md "Tuning ranges"), from the planner's plans
# on this floor's block states and the floor's queues, not from throughput:
#   python -m fc_harness.tuning_ranges --map MAP1 --rho 2 --every 5 --samples 3000 --out docs/ranges/
tuning: {gamma: [0.5, 5.5], rho: [0.5, 4.6]}
floor: {width_cells: 86, height_cells: 73}
blocks:
  size_cells: 5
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
    - {id: S01, position: [7, 0]}
    - {id: S02, position: [13, 0]}
    - {id: S03, position: [18, 0]}
    - {id: S04, position: [24, 0]}
    - {id: S05, position: [29, 0]}
    - {id: S06, position: [34, 0]}
    - {id: S07, position: [40, 0]}
    - {id: S08, position: [45, 0]}
    - {id: S09, position: [51, 0]}
    - {id: S10, position: [56, 0]}
    - {id: S11, position: [61, 0]}
    - {id: S12, position: [67, 0]}
    - {id: S13, position: [72, 0]}
    - {id: S14, position: [78, 0]}
    - {id: S15, position: [83, 0]}
