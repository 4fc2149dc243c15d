reglab: 1
study: paper-quick
description: >
  The paper's experiments 1-3 on few cells (tests, first tries): one real capture
  against transformed copies of itself (the paper's protocol) and one pair of
  neighbouring simulated Kinect V2 views (partial overlap, ground truth from the poses);
  experiment 4 (the sequence kind) on the first 4 views of the 36-view room pan, without
  loop closure: 30 degrees of a pan revisit nothing (paper.yaml closes the full loop).
seed: 7
data:
  - {files: {paths: [../../data/pcl-pairwise/capture0001.pcd]}, pairs: moved_copy, label: capture copies}
  - {kinect2: {mode: simulate, views: 24, seed: 1}, pairs: neighbours, max_pairs: 1, label: kinect2 neighbours}
  # experiment 4 on a short stretch of the 36-view pan (views 10 degrees apart)
  - {kinect2: {mode: simulate, trajectory: pan360, views: 36, seed: 1}, pairs: sequence, max_pairs: 3,
     label: room pan}
experiments:
  - name: repeatability
    kind: repeatability
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
      - {scale: {factor: [1.25]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d, sift3d, susan]}
  - name: matching
    kind: matching
    transforms:
      - {rotate: {axis: [z], degrees: [5]}}
      - {translate: {random: [0.5m]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d], descriptor: [shot, fpfh]}
    sweep: {param: descriptor.radius, from: 4cm, to: 10cm, steps: 3}
  - name: alignment
    kind: alignment
    transforms:
      - {rotate: {axis: [z], degrees: [5]}}
      - {translate: {random: [1m]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d], descriptor: [fpfh], refiner: [icp_point_to_point, icp_point_to_plane]}
    sweep: {param: descriptor.radius, from: 6cm, to: 10cm, steps: 2}
  - name: sequence
    kind: sequence                 # paper Fig. 6: cumulative error over the views
    matrix: {base: base-2cm.yaml, refiner: [icp_point_to_point, icp_point_to_plane]}
    coarse: [true, false]
    loop_closure: false
