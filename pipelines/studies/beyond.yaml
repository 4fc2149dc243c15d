reglab: 1
study: beyond
description: >
  The paper's best (ISS3D, SHOT, sample consensus, point-to-plane ICP, on the studies'
  2 cm base) beside the methods after the paper, on the same data and from the same
  start: the aligners fgr (Zhou 2016) and gnc_tls (Yang 2020) against ransac, and the
  refiners gicp (Segal 2009), colored_icp (Park 2017) and symmetric_icp (Rusinkiewicz
  2019) against point-to-plane. The data have colour, which coloured ICP needs: the
  mOSD tabletop scan learn17 moved by the paper's transforms, neighbouring simulated
  Kinect V2 views of the room, and (the sequence kind) the first views of the 36-view
  room pan by odometry alone. The report says, per dataset and transform, which wins.
seed: 7
data:
  - {files: {paths: [../../data/mosd/learn17.pcd]}, pairs: moved_copy, label: mOSD copies}
  - {kinect2: {mode: simulate, views: 24, seed: 1}, pairs: neighbours, max_pairs: 3, label: kinect2 neighbours}
  - {kinect2: {mode: simulate, trajectory: pan360, views: 36, seed: 1}, pairs: sequence, max_pairs: 5,
     label: room pan}
experiments:
  # every aligner with every refiner (12 pipelines): ransac with icp_point_to_plane is
  # the paper's best; a cell appears once in a study, so the comparison is one experiment
  - name: methods
    kind: alignment
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
    matrix: {base: base-2cm.yaml, aligner: [ransac, fgr, gnc_tls],
             refiner: [icp_point_to_plane, gicp, colored_icp, symmetric_icp]}
  - name: sequence
    kind: sequence
    matrix: {base: base-2cm.yaml, refiner: [icp_point_to_plane, gicp, colored_icp, symmetric_icp]}
    coarse: [true]
    loop_closure: false
