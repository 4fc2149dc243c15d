reglab: 1
study: paper-quick
description: >
  The paper's experiments 1-3 on few cells (tests, first tries): one real capture
  against transformed copies of itself (the paper's protocol) and one pair of
  neighbouring simulated Kinect V2 views (partial overlap, ground truth from the poses).
seed: 7
data:
  - {files: {paths: [../../../shared/data/pcl-pairwise/capture0001.pcd]}, pairs: moved_copy, label: capture copies}
  - {kinect2: {mode: simulate, views: 24, seed: 1}, pairs: neighbours, max_pairs: 1, label: kinect2 neighbours}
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
