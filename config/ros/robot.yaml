# `sslrl up robot`: two USB cameras, the uArm on its serial port, and the rest of the stack.
# Name stable devices (udev rules) rather than /dev/video0 and /dev/ttyACM0 where you can.
# Safety limits (table height, move box, workspace, keep-out volumes, start pose): config/ros/safety.yaml.
nodes:
  top_camera: {module: ros_nodes.camera_node}
  front_camera: {module: ros_nodes.camera_node}
  uarm_driver: {module: ros_nodes.driver_node}
  target: {module: ros_nodes.target_node}
  calibration: {module: ros_nodes.calibration_node}
  reset: {module: ros_nodes.reset_node}
  learner: {module: ros_nodes.learner_node, main: true}
parameters:
  top_camera: {camera: top, device: "0", width: 640, height: 480, fps: 30.0, small_size: 100}
  front_camera: {camera: front, device: "1", width: 640, height: 480, fps: 30.0, small_size: 100}
  uarm_driver:
    port: /dev/ttyACM0
    max_step_m: 0.015
    speed_m_per_s: 0.1
    watchdog_timeout_s: 1.0
  target: {camera: top, threshold_m: 0.03, cube_size_m: 0.025}
  calibration: {cameras: [top, front], directory: config/calibration, prefix: robot}
  reset: {cube_size_m: 0.025}
  learner: {agent: sac-aug-100, out: runs/robot, steps: 100000, mode: async}
