# `sslrl up twin`: the MuJoCo twin stands in for both cameras and the uArm driver; everything else is the
# robot stack unchanged. Each node runs as its own process with the parameters below.
# Safety limits (table height, move box, workspace, keep-out volumes, start pose): config/ros/safety.yaml.
nodes:
  twin: {module: ros_nodes.twin_node}
  target: {module: ros_nodes.target_node}
  calibration: {module: ros_nodes.calibration_node}
  reset: {module: ros_nodes.reset_node}
  learner: {module: ros_nodes.learner_node, main: true}
parameters:
  twin:
    real_time: true
    raw_rate_hz: 5.0
    small_rate_hz: 10.0
    small_size: 100
    max_step_m: 0.015
    speed_m_per_s: 0.15
    watchdog_timeout_s: 1.0
  target: {camera: top, threshold_m: 0.03, cube_size_m: 0.025}
  calibration: {cameras: [top], directory: config/calibration, prefix: twin, heights_m: [0.03, 0.08, 0.13],
                grid: [4, 4]}
  reset: {cube_size_m: 0.025}
  learner: {agent: sac-aug-100, out: runs/twin, steps: 100000, mode: sync}
