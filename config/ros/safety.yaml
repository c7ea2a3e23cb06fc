# The one safety geometry of the arm, read by the driver, the twin, the target node, the reset routine and
# `sslrl home` (uarm/safety.py). Metres in frame uarm_base (x forward, y left, z up). Every z below except
# table_z_m is a HEIGHT ABOVE THE TABLE TOP, so touching off a new table height moves everything with it.
#
# Site values (your table's measured height, your cameras' boxes) go in config/ros/safety.site.yaml (or the
# file named by $SSLRL_SAFETY_FILE): the same keys, only those you change. `sslrl jog touch-off` writes
# table_z_m there.
table_z_m: 0.0            # z of the table top in uarm_base (the arm's base stands on it when 0)
min_tool_height_m: 0.005  # the suction-cup tip never goes lower than this above the table, along any path
move_box:                 # the learner's action box: relative moves are clipped into it
  low: [0.16, -0.11, 0.03]   # 5 mm above the 25 mm cube ...
  high: [0.28, 0.11, 0.14]   # ... up to 140 mm above the table
workspace:                # absolute goals (reset, calibration, home) must lie in it, and every path stays in it
  low: [0.10, -0.20, 0.0]
  high: [0.32, 0.20, 0.20]
home: [0.20, 0.0, 0.13]   # the start pose of every episode (`sslrl home`)
keep_out:                 # boxes the tool never enters, along the whole joint-interpolated path
  base: {low: [-0.10, -0.09, -0.01], high: [0.09, 0.09, 0.30]}        # the arm's own base and column
  top_camera: {low: [0.17, -0.06, 0.74], high: [0.29, 0.06, 0.86]}   # camera body around its eye
  front_camera: {low: [0.58, -0.32, 0.24], high: [0.70, -0.20, 0.36]}
path_step_deg: 1.0        # joint-space sampling of G0 paths (1 deg is about 5 mm of tool travel)
