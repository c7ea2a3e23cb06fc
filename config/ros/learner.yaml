# `sslrl up learner --robot-host HOST`: the learner alone, on a learner host (a GPU workstation), against the
# robot host's `sslrl up robot --role robot` over the network (--network lan|wifi, default lan). It serves no
# /estop or /resume (the robot host's launcher does) and measures the robot host's clock before its first step.
# Its parameters are the learner's of config/ros/robot.yaml; the twin's learner side is `sslrl up twin --role
# learner --robot-host HOST`.
nodes:
  learner: {module: ros_nodes.learner_node, main: true}
parameters:
  learner: {agent: sac-aug-100, out: runs/robot, steps: 100000, mode: async}
