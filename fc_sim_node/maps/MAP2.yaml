# MAP2: a large floor for 1600 robots (the paper's fleet). 32 x 20 blocks of
# 5 x 5 cells at density 0.8 = 12800 pods (8 per robot, as MAP1); 102 pick
# stations along the whole perimeter, one at each lane end: 32 on the south
# edge, 32 on the north, 19 on the west and 19 on the east (15.7 robots per
# station). Stations stand "along the perimeter of a storage area" (Enright
# & Wurman 2011, Kiva Systems), and a picker is "supported by five to 10
# mobile robots" (Kiva's founder and CEO Mick Mountz, as a trade-press
# article quotes him: a secondary source): 25 robots per
# station on two edges left a fifth of the fleet or more idle (docs/simulator.md,
# "Regime"). 1.2 m cells: 271 m x 173 m.
name: MAP2
description: large floor, 1600 robots, 102 stations along the perimeter
cell_m: 1.2
robots: 1600
# ESC tuning ranges (docs/esc.md "Tuning ranges"), from the planner's plans
# on this floor's block states and the floor's queues, not from throughput:
#   python -m fc_harness.tuning_ranges --map MAP2 --robots 1600 --rho 3 --every 5 --samples 3000 --out docs/ranges/
tuning: {gamma: [0.5, 5.5], rho: [0.5, 3.9]}
floor: {width_cells: 226, height_cells: 144}
blocks:
  size_cells: 5
  rows: 20
  cols: 32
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
    - {id: S01, position: [9, 0]}
    - {id: S02, position: [16, 0]}
    - {id: S03, position: [23, 0]}
    - {id: S04, position: [31, 0]}
    - {id: S05, position: [38, 0]}
    - {id: S06, position: [45, 0]}
    - {id: S07, position: [52, 0]}
    - {id: S08, position: [59, 0]}
    - {id: S09, position: [66, 0]}
    - {id: S10, position: [73, 0]}
    - {id: S11, position: [80, 0]}
    - {id: S12, position: [88, 0]}
    - {id: S13, position: [95, 0]}
    - {id: S14, position: [102, 0]}
    - {id: S15, position: [109, 0]}
    - {id: S16, position: [116, 0]}
    - {id: S17, position: [123, 0]}
    - {id: S18, position: [130, 0]}
    - {id: S19, position: [137, 0]}
    - {id: S20, position: [145, 0]}
    - {id: S21, position: [152, 0]}
    - {id: S22, position: [159, 0]}
    - {id: S23, position: [166, 0]}
    - {id: S24, position: [173, 0]}
    - {id: S25, position: [180, 0]}
    - {id: S26, position: [187, 0]}
    - {id: S27, position: [194, 0]}
    - {id: S28, position: [202, 0]}
    - {id: S29, position: [209, 0]}
    - {id: S30, position: [216, 0]}
    - {id: S31, position: [223, 0]}
    - {id: N00, position: [2, 143]}
    - {id: N01, position: [9, 143]}
    - {id: N02, position: [16, 143]}
    - {id: N03, position: [23, 143]}
    - {id: N04, position: [31, 143]}
    - {id: N05, position: [38, 143]}
    - {id: N06, position: [45, 143]}
    - {id: N07, position: [52, 143]}
    - {id: N08, position: [59, 143]}
    - {id: N09, position: [66, 143]}
    - {id: N10, position: [73, 143]}
    - {id: N11, position: [80, 143]}
    - {id: N12, position: [88, 143]}
    - {id: N13, position: [95, 143]}
    - {id: N14, position: [102, 143]}
    - {id: N15, position: [109, 143]}
    - {id: N16, position: [116, 143]}
    - {id: N17, position: [123, 143]}
    - {id: N18, position: [130, 143]}
    - {id: N19, position: [137, 143]}
    - {id: N20, position: [145, 143]}
    - {id: N21, position: [152, 143]}
    - {id: N22, position: [159, 143]}
    - {id: N23, position: [166, 143]}
    - {id: N24, position: [173, 143]}
    - {id: N25, position: [180, 143]}
    - {id: N26, position: [187, 143]}
    - {id: N27, position: [194, 143]}
    - {id: N28, position: [202, 143]}
    - {id: N29, position: [209, 143]}
    - {id: N30, position: [216, 143]}
    - {id: N31, position: [223, 143]}
    - {id: W00, position: [0, 8]}
    - {id: W01, position: [0, 15]}
    - {id: W02, position: [0, 22]}
    - {id: W03, position: [0, 29]}
    - {id: W04, position: [0, 36]}
    - {id: W05, position: [0, 43]}
    - {id: W06, position: [0, 50]}
    - {id: W07, position: [0, 57]}
    - {id: W08, position: [0, 64]}
    - {id: W09, position: [0, 71]}
    - {id: W10, position: [0, 78]}
    - {id: W11, position: [0, 85]}
    - {id: W12, position: [0, 92]}
    - {id: W13, position: [0, 99]}
    - {id: W14, position: [0, 106]}
    - {id: W15, position: [0, 113]}
    - {id: W16, position: [0, 120]}
    - {id: W17, position: [0, 127]}
    - {id: W18, position: [0, 134]}
    - {id: E00, position: [225, 8]}
    - {id: E01, position: [225, 15]}
    - {id: E02, position: [225, 22]}
    - {id: E03, position: [225, 29]}
    - {id: E04, position: [225, 36]}
    - {id: E05, position: [225, 43]}
    - {id: E06, position: [225, 50]}
    - {id: E07, position: [225, 57]}
    - {id: E08, position: [225, 64]}
    - {id: E09, position: [225, 71]}
    - {id: E10, position: [225, 78]}
    - {id: E11, position: [225, 85]}
    - {id: E12, position: [225, 92]}
    - {id: E13, position: [225, 99]}
    - {id: E14, position: [225, 106]}
    - {id: E15, position: [225, 113]}
    - {id: E16, position: [225, 120]}
    - {id: E17, position: [225, 127]}
    - {id: E18, position: [225, 134]}
