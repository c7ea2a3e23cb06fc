# `sslrl up twin-serial`: the twin's cameras and its serial emulator, with the REAL uArm driver node talking
# to the emulated arm on a pseudo-terminal. The rest of the stack is unchanged.
nodes:
  twin: {module: ros_nodes.twin_serial_node}
  uarm_driver: {module: ros_nodes.driver_node}
  target: {module: ros_nodes.target_node}
  calibration: {module: ros_nodes.calibration_node}
  reset: {module: ros_nodes.reset_node}
  learner: {module: ros_nodes.learner_node, main: true}
parameters:
  twin: {dialect: "4.x", serial_link: /tmp/sslrl-uarm, raw_rate_hz: 5.0, small_rate_hz: 10.0, small_size: 100}
  uarm_driver:
    port: /tmp/sslrl-uarm
    workspace_min: [0.10, -0.20, 0.0]
    workspace_max: [0.32, 0.20, 0.20]
    move_min: [0.16, -0.11, 0.03]
    move_max: [0.28, 0.11, 0.14]
    max_step_m: 0.015
    speed_mm_per_s: 150.0
  target: {camera: top, threshold_m: 0.03, table_height_m: 0.0, cube_size_m: 0.025,
           move_min: [0.16, -0.11, 0.03], move_max: [0.28, 0.11, 0.14]}
  calibration: {cameras: [top], directory: config/calibration, prefix: twin, heights_mm: [30.0, 80.0, 130.0],
                grid: [4, 4]}
  reset: {start_mm: [200.0, 0.0, 130.0], table_height_mm: 0.0, cube_size_mm: 25.0}
  learner: {agent: sac-aug-100, out: runs/twin-serial, steps: 100000, mode: sync}
