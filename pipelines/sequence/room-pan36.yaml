reglab: 1
name: room-pan36
# The paper's experiment 4 on the simulated Kinect V2: a 360-degree pan of 36
# views (10 degrees apart) turning in place in the built-in room, every noise
# term on, ground-truth poses with every frame.
data:
  source: {kinect2: {mode: simulate, trajectory: pan360, views: 36, seed: 1}}
