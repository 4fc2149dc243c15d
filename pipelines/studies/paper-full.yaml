reglab: 1
study: paper-full
description: >
  Experiments 1-3 of Amamra & Boumaza (DESIGN section 1) with the paper's own ranges,
  at the resolution of the captures (base-full.yaml: no voxel grid): repeatability
  over a distance threshold of 0-3 cm in 30 steps (the kind's default eps), matching
  success and misalignment over a descriptor radius of 0.5-5 cm in 0.5 cm steps
  (3.5, 4.0 and 4.5 cm among them; a radius of 0 describes nothing). A real PCL
  Kinect capture is run under both protocols: exact_copy, the paper's (the copy is
  the preprocessed capture moved point for point, its key points the capture's
  moved, a match correct when it pairs a point with its own image), and
  moved_copy, ours (moved first, preprocessed after, a match correct within tau =
  1 cm); the report puts them side by side. Neighbouring simulated Kinect V2 views
  of the room come from three seeds under one label, so every curve point of that
  dataset is a mean over three seeds and the report gives its spread.
  paper.yaml is the quick 2 cm version; this one is long on 2 cores: shard it
  (`reglab study ... --shard I/N`, examples/slurm/) and merge. Measured (2160
  cells, one thread per shard, on a 2-core machine whose other core was busy):
  4 SLURM shards of 540 cells took 1100, 1161, 1257 and 1276 s (21 min on 4
  nodes; 80 min one after another on one core, 4793 s), the merge 3 s (an
  earlier build). Unsharded, at d70855f (one process, one thread, the other core
  busy with builds, tests and benchmarks most of the time): 69 min; cell seconds
  alignment 2348, matching 1347, repeatability 458. 519 of the 1200 alignment
  cells ok, 681 failed, all of them the room: at full resolution two different
  noisy views of it share few key points (6-12 % repeat within 1 cm, against
  82-96 % for the capture's copies) and descriptors of 0.5-5 cm find 1-7 correct
  matches among thousands (success rate 0.001), so RANSAC sees 1.8 inliers on
  average in the failed cells (11.3 in the 39 that succeed). The capture's 480
  cells are all ok.
seed: 7
data:
  - {files: {paths: [../../data/pcl-pairwise/capture0001.pcd]}, pairs: exact_copy, label: capture exact copies}
  - {files: {paths: [../../data/pcl-pairwise/capture0001.pcd]}, pairs: moved_copy, label: capture moved copies}
  - {kinect2: {mode: simulate, views: 24, seed: 1}, pairs: neighbours, max_pairs: 1, label: room neighbours}
  - {kinect2: {mode: simulate, views: 24, seed: 2}, pairs: neighbours, max_pairs: 1, label: room neighbours}
  - {kinect2: {mode: simulate, views: 24, seed: 3}, pairs: neighbours, max_pairs: 1, label: room neighbours}
tau: 1cm                           # matching on the moved copy and the neighbours (an exact copy needs none)
experiments:
  - name: repeatability
    kind: repeatability            # paper Fig. 2: eps 0..3 cm in 30 steps
    transforms:
      - {rotate: {axis: [x, y, z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
      - {scale: {factor: [1.25]}}
    matrix: {base: base-full.yaml, detector: [iss3d, sift3d, harris3d, susan]}
  - name: matching
    kind: matching                 # paper Fig. 4: success rate over the descriptor radius
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [0.5m, 1.5m]}}
    matrix: {base: base-full.yaml, detector: [iss3d, sift3d], descriptor: [shot, fpfh]}
    sweep: {param: descriptor.radius, from: 0.5cm, to: 5cm, steps: 10}
  - name: alignment
    kind: alignment                # paper Fig. 5: misalignment after coarse + ICP
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
    matrix: {base: base-full.yaml, detector: [iss3d, sift3d], descriptor: [shot, fpfh],
             refiner: [icp_point_to_point, icp_point_to_plane]}
    sweep: {param: descriptor.radius, from: 0.5cm, to: 5cm, steps: 10}
