"""The ``sslrl`` command line: wires the learning core, the twin, calibration and the ROS stack together."""
