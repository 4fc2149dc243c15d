reglab: 1
name: frag115-orbit36
# A 360-degree sequence of 36 views around the real scanned mesh frag_115
# (Open3D test data: a living-room fragment, about 1.7 x 1.9 x 1.0 m from
# (0.84, 0.92, 0.57) to (2.57, 2.81, 1.61)). A pan turning in place at its centre
# sees the room over only about 200 degrees (data/open3d/README.md), so
# the camera orbits the scene centre at 2 m looking inward, every noise term on.
data:
  source:
    kinect2:
      mode: simulate
      scene: ../../data/open3d/frag_115.ply
      trajectory: pan360
      pan: orbit
      radius: 2m
      height: 1.6m
      tilt: -20deg
      views: 36
      seed: 1
