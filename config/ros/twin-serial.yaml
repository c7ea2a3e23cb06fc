# `sslrl up twin-serial`: the twin's cameras and its serial emulator, with the REAL uArm driver node talking
# to the emulated arm on a pseudo-terminal. The rest of the stack is unchanged.
# Safety limits (table height, move box, workspace, keep-out volumes, start pose): config/ros/safety.yaml.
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
    max_step_m: 0.015
    speed_m_per_s: 0.15
  target: {camera: top, threshold_m: 0.03, cube_size_m: 0.025}
  calibration: {cameras: [top], directory: config/calibration, prefix: twin, heights_m: [0.03, 0.08, 0.13],
                grid: [4, 4]}
  reset: {cube_size_m: 0.025}
  learner: {agent: sac-aug-100, out: runs/twin-serial, steps: 100000, mode: sync}
