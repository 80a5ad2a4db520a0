# `python -m sweeps.insertion_margin [scene=<variant>] [demos=N] [biases=[...]]`: how large a
# constant sideways command the expert's insertion tolerates before it stops seating, in each
# hole geometry. Every other number is the scene's and the expert's.
env: zero_noise     # noise level: conf/train/env/<env>.yaml
scene: reference    # scene variant: conf/train/scene/<scene>.yaml
shapes:             # the hole geometries compared: a name -> its env overrides
  box_ring: [scene.hole_adapter.hole_shape=box_ring, scene.hole_adapter.ring_pieces=16]
  prisms: [scene.hole_adapter.hole_shape=prisms, scene.hole_adapter.ring_pieces=32]
demos: 5            # the training split's first original demos (seed 0's), each a start
biases: [0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.6]  # m/s added to both arms' command while inserting (GAIL's mean: 0.3-0.6)
axis: [1.0, 0.0, 0.0]  # its direction in the world frame (x: sideways across the pins' row)
out: outputs/insertion_margin.json
progress: true
