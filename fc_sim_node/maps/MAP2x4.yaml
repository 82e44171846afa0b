# MAP2x4: four times MAP2, for scale (issue 24): 64 x 40 blocks of 5 x 5
# cells at density 0.8 = 51200 pods (8 per robot, as MAP1 and MAP2), 6400
# robots; 206 pick stations along the perimeter, one at each lane end as on
# MAP2: 64 on the south edge, 64 on the north, 39 on the west and 39 on the
# east (31.1 robots per station: the perimeter has twice MAP2's lane ends,
# not four times). Same blocks, lanes, stations and pick times as MAP2;
# 1.2 m cells: 540 m x 341 m. The tuning ranges are MAP2's (same blocks;
# not derived on this floor).
name: MAP2x4
description: four times MAP2 for scale, 6400 robots, 206 stations along the perimeter
cell_m: 1.2
robots: 6400
tuning: {gamma: [0.5, 5.5], rho: [0.5, 3.9]}
floor: {width_cells: 450, height_cells: 284}
blocks:
  size_cells: 5
  rows: 40
  cols: 64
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
    - {id: S04, position: [30, 0]}
    - {id: S05, position: [37, 0]}
    - {id: S06, position: [44, 0]}
    - {id: S07, position: [51, 0]}
    - {id: S08, position: [59, 0]}
    - {id: S09, position: [66, 0]}
    - {id: S10, position: [73, 0]}
    - {id: S11, position: [80, 0]}
    - {id: S12, position: [87, 0]}
    - {id: S13, position: [94, 0]}
    - {id: S14, position: [101, 0]}
    - {id: S15, position: [108, 0]}
    - {id: S16, position: [115, 0]}
    - {id: S17, position: [122, 0]}
    - {id: S18, position: [129, 0]}
    - {id: S19, position: [136, 0]}
    - {id: S20, position: [143, 0]}
    - {id: S21, position: [150, 0]}
    - {id: S22, position: [157, 0]}
    - {id: S23, position: [164, 0]}
    - {id: S24, position: [172, 0]}
    - {id: S25, position: [179, 0]}
    - {id: S26, position: [186, 0]}
    - {id: S27, position: [193, 0]}
    - {id: S28, position: [200, 0]}
    - {id: S29, position: [207, 0]}
    - {id: S30, position: [214, 0]}
    - {id: S31, position: [221, 0]}
    - {id: S32, position: [228, 0]}
    - {id: S33, position: [235, 0]}
    - {id: S34, position: [242, 0]}
    - {id: S35, position: [249, 0]}
    - {id: S36, position: [256, 0]}
    - {id: S37, position: [263, 0]}
    - {id: S38, position: [270, 0]}
    - {id: S39, position: [277, 0]}
    - {id: S40, position: [285, 0]}
    - {id: S41, position: [292, 0]}
    - {id: S42, position: [299, 0]}
    - {id: S43, position: [306, 0]}
    - {id: S44, position: [313, 0]}
    - {id: S45, position: [320, 0]}
    - {id: S46, position: [327, 0]}
    - {id: S47, position: [334, 0]}
    - {id: S48, position: [341, 0]}
    - {id: S49, position: [348, 0]}
    - {id: S50, position: [355, 0]}
    - {id: S51, position: [362, 0]}
    - {id: S52, position: [369, 0]}
    - {id: S53, position: [376, 0]}
    - {id: S54, position: [383, 0]}
    - {id: S55, position: [390, 0]}
    - {id: S56, position: [398, 0]}
    - {id: S57, position: [405, 0]}
    - {id: S58, position: [412, 0]}
    - {id: S59, position: [419, 0]}
    - {id: S60, position: [426, 0]}
    - {id: S61, position: [433, 0]}
    - {id: S62, position: [440, 0]}
    - {id: S63, position: [447, 0]}
    - {id: N00, position: [2, 283]}
    - {id: N01, position: [9, 283]}
    - {id: N02, position: [16, 283]}
    - {id: N03, position: [23, 283]}
    - {id: N04, position: [30, 283]}
    - {id: N05, position: [37, 283]}
    - {id: N06, position: [44, 283]}
    - {id: N07, position: [51, 283]}
    - {id: N08, position: [59, 283]}
    - {id: N09, position: [66, 283]}
    - {id: N10, position: [73, 283]}
    - {id: N11, position: [80, 283]}
    - {id: N12, position: [87, 283]}
    - {id: N13, position: [94, 283]}
    - {id: N14, position: [101, 283]}
    - {id: N15, position: [108, 283]}
    - {id: N16, position: [115, 283]}
    - {id: N17, position: [122, 283]}
    - {id: N18, position: [129, 283]}
    - {id: N19, position: [136, 283]}
    - {id: N20, position: [143, 283]}
    - {id: N21, position: [150, 283]}
    - {id: N22, position: [157, 283]}
    - {id: N23, position: [164, 283]}
    - {id: N24, position: [172, 283]}
    - {id: N25, position: [179, 283]}
    - {id: N26, position: [186, 283]}
    - {id: N27, position: [193, 283]}
    - {id: N28, position: [200, 283]}
    - {id: N29, position: [207, 283]}
    - {id: N30, position: [214, 283]}
    - {id: N31, position: [221, 283]}
    - {id: N32, position: [228, 283]}
    - {id: N33, position: [235, 283]}
    - {id: N34, position: [242, 283]}
    - {id: N35, position: [249, 283]}
    - {id: N36, position: [256, 283]}
    - {id: N37, position: [263, 283]}
    - {id: N38, position: [270, 283]}
    - {id: N39, position: [277, 283]}
    - {id: N40, position: [285, 283]}
    - {id: N41, position: [292, 283]}
    - {id: N42, position: [299, 283]}
    - {id: N43, position: [306, 283]}
    - {id: N44, position: [313, 283]}
    - {id: N45, position: [320, 283]}
    - {id: N46, position: [327, 283]}
    - {id: N47, position: [334, 283]}
    - {id: N48, position: [341, 283]}
    - {id: N49, position: [348, 283]}
    - {id: N50, position: [355, 283]}
    - {id: N51, position: [362, 283]}
    - {id: N52, position: [369, 283]}
    - {id: N53, position: [376, 283]}
    - {id: N54, position: [383, 283]}
    - {id: N55, position: [390, 283]}
    - {id: N56, position: [398, 283]}
    - {id: N57, position: [405, 283]}
    - {id: N58, position: [412, 283]}
    - {id: N59, position: [419, 283]}
    - {id: N60, position: [426, 283]}
    - {id: N61, position: [433, 283]}
    - {id: N62, position: [440, 283]}
    - {id: N63, position: [447, 283]}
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
    - {id: W19, position: [0, 141]}
    - {id: W20, position: [0, 148]}
    - {id: W21, position: [0, 155]}
    - {id: W22, position: [0, 162]}
    - {id: W23, position: [0, 169]}
    - {id: W24, position: [0, 176]}
    - {id: W25, position: [0, 183]}
    - {id: W26, position: [0, 190]}
    - {id: W27, position: [0, 197]}
    - {id: W28, position: [0, 204]}
    - {id: W29, position: [0, 211]}
    - {id: W30, position: [0, 218]}
    - {id: W31, position: [0, 225]}
    - {id: W32, position: [0, 232]}
    - {id: W33, position: [0, 239]}
    - {id: W34, position: [0, 246]}
    - {id: W35, position: [0, 253]}
    - {id: W36, position: [0, 260]}
    - {id: W37, position: [0, 267]}
    - {id: W38, position: [0, 274]}
    - {id: E00, position: [449, 8]}
    - {id: E01, position: [449, 15]}
    - {id: E02, position: [449, 22]}
    - {id: E03, position: [449, 29]}
    - {id: E04, position: [449, 36]}
    - {id: E05, position: [449, 43]}
    - {id: E06, position: [449, 50]}
    - {id: E07, position: [449, 57]}
    - {id: E08, position: [449, 64]}
    - {id: E09, position: [449, 71]}
    - {id: E10, position: [449, 78]}
    - {id: E11, position: [449, 85]}
    - {id: E12, position: [449, 92]}
    - {id: E13, position: [449, 99]}
    - {id: E14, position: [449, 106]}
    - {id: E15, position: [449, 113]}
    - {id: E16, position: [449, 120]}
    - {id: E17, position: [449, 127]}
    - {id: E18, position: [449, 134]}
    - {id: E19, position: [449, 141]}
    - {id: E20, position: [449, 148]}
    - {id: E21, position: [449, 155]}
    - {id: E22, position: [449, 162]}
    - {id: E23, position: [449, 169]}
    - {id: E24, position: [449, 176]}
    - {id: E25, position: [449, 183]}
    - {id: E26, position: [449, 190]}
    - {id: E27, position: [449, 197]}
    - {id: E28, position: [449, 204]}
    - {id: E29, position: [449, 211]}
    - {id: E30, position: [449, 218]}
    - {id: E31, position: [449, 225]}
    - {id: E32, position: [449, 232]}
    - {id: E33, position: [449, 239]}
    - {id: E34, position: [449, 246]}
    - {id: E35, position: [449, 253]}
    - {id: E36, position: [449, 260]}
    - {id: E37, position: [449, 267]}
    - {id: E38, position: [449, 274]}
