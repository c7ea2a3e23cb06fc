"""Bringing up and watching the robot: ``sslrl doctor``, ``sslrl snapshot``, ``sslrl video``."""
