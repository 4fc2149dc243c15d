reglab: 1
study: paper
description: >
  Experiments 1-3 of Amamra & Boumaza (DESIGN section 1) in one study. Every figure
  exists twice: for the paper's protocol (a real PCL Kinect capture against
  transformed copies of itself, preprocessed after the transform) and for real
  partial overlap (neighbouring simulated Kinect V2 views of the built-in room and
  of the scanned room mesh frag_115.ply, ground truth from the poses; the pan starts at
  120 deg, inside the arc the partial scan covers: see data/open3d/README.md).
  Experiment 4 (kind sequence, paper Fig. 6) registers 36-view 360-degree sequences of
  the room (a pan in place) and of frag_115 (an orbit: a pan in place sees that partial
  scan over only about 200 degrees) with point-to-point / point-to-plane ICP, with and
  without coarse alignment, and reports each with and without loop closure.
  Frames are voxelised at 2 cm (base-2cm.yaml) to fit the study in minutes on 2 cores.
seed: 7
data:
  - {files: {paths: [../../data/pcl-pairwise/capture0001.pcd]},
     pairs: moved_copy, label: capture copies}
  - {kinect2: {mode: simulate, views: 24, seed: 1}, pairs: neighbours, max_pairs: 1, label: room neighbours}
  - {kinect2: {mode: simulate, scene: ../../data/open3d/frag_115.ply, views: 24, start_yaw: 120deg, seed: 2},
     pairs: neighbours, max_pairs: 1, label: frag_115 neighbours}
  # experiment 4: 360-degree sequences of 36 views with ground truth (pipelines/sequence/)
  - {kinect2: {mode: simulate, trajectory: pan360, views: 36, seed: 1}, pairs: sequence, label: room pan}
  - {kinect2: {mode: simulate, scene: ../../data/open3d/frag_115.ply, trajectory: pan360, pan: orbit,
               radius: 2m, height: 1.6m, tilt: -20deg, views: 36, seed: 1},
     pairs: sequence, label: frag_115 orbit}
experiments:
  - name: repeatability
    kind: repeatability            # paper Fig. 2: eps 0..3 cm in 30 steps
    transforms:
      - {rotate: {axis: [x, y, z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
      - {scale: {factor: [1.25]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d, sift3d, harris3d, susan]}
  - name: matching
    kind: matching                 # paper Fig. 4: success rate over the descriptor radius
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [0.5m, 1.5m]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d, sift3d], descriptor: [shot, fpfh]}
    sweep: {param: descriptor.radius, from: 4cm, to: 12cm, steps: 3}
  - name: alignment
    kind: alignment                # paper Fig. 5: misalignment after coarse + ICP
    transforms:
      - {rotate: {axis: [z], degrees: [5, 40]}}
      - {translate: {random: [1m]}}
    matrix: {base: base-2cm.yaml, detector: [iss3d, sift3d], descriptor: [shot, fpfh],
             refiner: [icp_point_to_point, icp_point_to_plane]}
    sweep: {param: descriptor.radius, from: 6cm, to: 10cm, steps: 2}
  - name: sequence
    kind: sequence                 # paper Fig. 6: cumulative error over the views
    matrix: {base: base-2cm.yaml, refiner: [icp_point_to_point, icp_point_to_plane]}
    coarse: [true, false]
    loop_closure: true
