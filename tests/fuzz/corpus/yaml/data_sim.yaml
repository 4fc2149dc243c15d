reglab: 1
data:
  source: {kinect2: {mode: simulate, views: 4, no_such: 1}}
  frames: {source: 1, target: 0}
