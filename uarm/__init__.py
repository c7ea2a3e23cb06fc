"""The uArm Swift Pro without simulation or ROS: kinematics and reachability of both firmware dialects
(``kinematics``), the client's wire format (``wire``), the serial client (``serial_client``, made of the request/reply
channel ``serial_channel``, the board session ``serial_session`` and per-dialect move confirmation ``serial_moves``),
the backend protocol the driver node talks to (``backend``), the one safety geometry (``safety``), the supervisor
every command passes before the wire (``supervisor``), the driver's command execution and stop path
(``arm_execution``) and the physical reset routine (``reset_routine``).

Imports nothing of the project's and neither MuJoCo nor rclpy: the real driver loads only this.
"""
