"""Every topic, service, message type, frame and QoS of the stack, in one place.

Units on the wire are SI (metres, seconds); millimetres live only inside the uArm driver and the twin.
Positions are in frame ``uarm_base`` (x forward, y left, z up, origin at the arm's base axis on the
mounting plane, as the firmware reports). Everything a learning step must line up carries a header stamp.
Tests and nodes import these names instead of repeating strings.

Step protocol (DESIGN.md): the learner publishes a bounded relative move on ``MOVE``; the driver executes it
(or refuses it) and answers on ``COMMAND_RESULT`` with the command's stamp echoed and the reached pose, and
publishes the reached pose on ``POSE``; the learner then takes the first small camera frames and the first
reward stamped after that pose. At the end of an episode it calls ``RESET``.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, TimeReference
from std_msgs.msg import Header, UInt8, UInt8MultiArray
from std_srvs.srv import SetBool, Trigger

BASE_FRAME = "uarm_base"
CAMERAS = ("top", "front")

# QoS: drivers publish reliable; consumers of sensor streams subscribe with the sensor-data profile;
# latched state (the calibration) is transient-local so late joiners get it.
DRIVER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE)
SENSOR_QOS = qos_profile_sensor_data
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
# Viewing images across a link: reliable (a JPEG is many DDS fragments: best effort loses whole frames on a lossy
# link) and keep-last 1 (a slow link skips frames instead of queueing them).
LINK_IMAGE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class Topic:
    name: str
    type: type
    qos_pub: QoSProfile
    qos_sub: QoSProfile
    doc: str


@dataclass(frozen=True)
class Service:
    name: str
    type: type
    doc: str


def image_raw(camera: str) -> Topic:
    return Topic(f"/{camera}/image_raw", Image, DRIVER_QOS, SENSOR_QOS,
                 "rgb8 at the camera's native size (640x480), stamped at capture")


def image_small(camera: str) -> Topic:
    return Topic(f"/{camera}/image_small", Image, DRIVER_QOS, SENSOR_QOS,
                 "rgb8 resized for the learner (100x100 by default); on a camera node the raw frame's capture "
                 "stamp, on the twin stamped at its own render (small_rate_hz)")


def image_compressed(camera: str) -> Topic:
    return Topic(f"/{camera}/image_raw/compressed", CompressedImage, LINK_IMAGE_QOS, LINK_IMAGE_QOS,
                 "format jpeg: the raw frame (its stamp) at jpeg_quality (80), at most jpeg_rate_hz, encoded only "
                 "while someone subscribes: for viewing from another host (`sslrl view --compressed`), so raw "
                 "frames never cross the link")


def calibration(camera: str) -> Topic:
    return Topic(f"/calibration/{camera}", CameraInfo, LATCHED_QOS, LATCHED_QOS,
                 "fitted map: p = 3x4 projection from uarm_base metres to pixels, width/height of the fit")


# The arm (served by the uArm driver node on the robot, by the twin node in simulation).
MOVE = Topic("/uarm/move", Vector3Stamped, COMMAND_QOS, COMMAND_QOS,
             "relative tool move in metres (uarm_base); the driver bounds and workspace-checks it")
GOAL = Topic("/uarm/goal", PointStamped, COMMAND_QOS, COMMAND_QOS,
             "absolute tool target in metres (uarm_base), for reset and calibration routines")
POSE = Topic("/uarm/pose", PointStamped, DRIVER_QOS, SENSOR_QOS,
             "measured tool (suction-cup tip) position in metres, after every command and periodically")
COMMAND_RESULT = Topic("/uarm/command_result", DiagnosticStatus, COMMAND_QOS, COMMAND_QOS,
                       "one per MOVE/GOAL: level OK (done), WARN (interrupted by a stop: never done) or ERROR "
                       "(refused, dropped, failed), message, values command_stamp, latch, reason (done, refused, "
                       "stale, stopped, interrupted, link, power: see COMMAND_REASONS), and reached_stamp, x, y, z "
                       "(metres) when the pose is known")
COMMAND_REASONS = ("done", "refused", "stale", "stopped", "interrupted", "link", "power")
"""COMMAND_RESULT's ``reason``: link (the port or the firmware failed) and power (no external power) are faults of
the robot that a learner rides through; the others are ordinary outcomes of a step."""
FAULT_REASONS = ("link", "power")
PUMP_STATUS = Topic("/uarm/pump_status", UInt8, DRIVER_QOS, COMMAND_QOS,
                    "0 off, 1 on and nothing held, 2 holding an object (firmware P2231)")
DRIVER_STATUS = Topic("/uarm/status", DiagnosticArray, DRIVER_QOS, COMMAND_QOS,
                      "driver health: dialect, connection, faults seen, watchdog (watchdog_stops; "
                      "watchdog_silences: no command for 2 bounds after a relative move, the arm holding still; "
                      "watchdog_timeout_s: the learner checks its step cycle against it at start), the stop latch "
                      "(latch, latch_source, latch_reason)")
LATCH = Topic("/uarm/latch", DiagnosticStatus, LATCHED_QOS, LATCHED_QOS,
              "the stop latch, on every change and at 1 Hz: level ERROR engaged / OK released, message says by "
              "whom and why; values engaged, source, reason, count")
PUMP = Service("/uarm/pump", SetBool, "suction pump on (true) or off (false); pump on is refused while the stop "
                                      "latch is engaged; a call not executed within pump_timeout_s is cancelled")
STOP = Service("/uarm/stop", Trigger, "stop the arm now and drop queued commands (not latched); the pump keeps "
                                      "its state. Served ahead of everything, answers within milliseconds")
ARM_ESTOP = Service("/uarm/estop", Trigger, "LATCHED emergency stop: stop the arm, pump off, drop queued commands "
                                            "and refuse every motion and pump-on until /uarm/release")
ARM_RELEASE = Service("/uarm/release", Trigger, "release the stop latch (a deliberate act: `sslrl resume`)")

# Perception and reward.
TARGET = Topic("/target/position", PointStamped, DRIVER_QOS, SENSOR_QOS,
               "cube centre in metres (uarm_base), stamped with the image it was seen in; not published "
               "when no cube is found")
REWARD = Topic("/target/reward", DiagnosticArray, DRIVER_QOS, COMMAND_QOS,
               "stamped with the pose it was computed from; status[0].values: reward, distance_m (nan when no "
               "cube is found), success, target_found, and target_reason when not found (status[0] then WARN, "
               "its message the reason: the learner pauses the episode instead of learning from it)")
TARGET_STATUS = Topic("/target/status", DiagnosticStatus, DRIVER_QOS, COMMAND_QOS,
                      "one per target-camera frame, stamped in values.stamp with the image's: level OK found or "
                      "held (message: held while the arm may be covering the cube), ERROR no target with the "
                      "reason as message (two cube-sized blobs, a blob at the image edge, the arm covering it, "
                      "no cube in view); values found, held, stamp")

TARGET_DEBUG = Topic("/target/debug_image", Image, DRIVER_QOS, SENSOR_QOS,
                     "rgb8 raw frame of the target camera annotated: the cube's bbox and centroid, the projected "
                     "move box, distance and reward (published while someone subscribes)")
TARGET_MASK = Topic("/target/mask_image", Image, DRIVER_QOS, SENSOR_QOS,
                    "mono8 colour-threshold mask of the target camera's frame, what the cube detector keeps "
                    "(published while someone subscribes; tune the thresholds with `sslrl target tune`)")
CALIBRATION_DEBUG = Topic("/calibration/debug_image", Image, DRIVER_QOS, SENSOR_QOS,
                          "rgb8 frame of the last tag detection of the calibration routine, the tag drawn")

TARGET_FORGET = Service("/target/forget", Trigger, "drop the held cube estimate (the reset moved the cube)")

# Routines.
RESET = Service("/reset", Trigger, "the paper's automatic reset: pick the cube, drop it at random, re-detect it, "
                                   "go to the start pose; a call while a reset runs joins it (answered with its "
                                   "outcome, no second reset)")
RESET_OUTCOME = Topic("/reset/outcome", DiagnosticStatus, LATCHED_QOS, LATCHED_QOS,
                      "the reset node's state, on every change and at 1 Hz, so that a learner whose /reset reply "
                      "was lost reads it here: values state (running, idle), reset (number of the latest reset "
                      "started, 0 none), started_stamp (its start), stamp (this message's), calls, success (the "
                      "latest finished reset's, empty before the first); level OK / ERROR and message: the latest "
                      "finished reset's reply")
CALIBRATE = Service("/calibration/run", Trigger, "drive the arm through the calibration poses, fit and save "
                                                 "the map, publish it latched")

# Safety: the launcher serves ESTOP (and its `s` key does the same): STOP the arm and pause the learner.
LEARNER_PAUSE = Service("/learner/pause", SetBool, "pause (true) or resume (false) the learner: a paused step() "
                                                   "sends no move until resumed")
ESTOP = Service("/estop", Trigger, "emergency stop, served by `sslrl up` (and its s key): calls /uarm/estop and "
                                   "/learner/pause(true) at once; undo with /resume")
RESUME = Service("/resume", Trigger, "served by `sslrl up`: calls /uarm/release and /learner/pause(false)")

# The learner's state, for the operator (console, `sslrl status`, the live view).
LEARNER_STATES = ("running", "paused", "latched", "fault", "retrying", "finished", "stopped")
LEARNER_STATUS = Topic("/learner/status", DiagnosticStatus, LATCHED_QOS, LATCHED_QOS,
                       "the learner's state, on every change and at 1 Hz: message says what happened; values state "
                       "(running, paused, latched: waiting for `sslrl resume`, fault, retrying, finished, stopped), "
                       "action (what the operator should do), env_step, steps, faults, the step timing late_steps, "
                       "step_p50_s, step_p95_s, the link rx_bytes_per_s and tx_bytes_per_s (the learner's messages "
                       "each way, last 3 s), clock_offset_s on two hosts, and retry_in_s while retrying; level OK "
                       "running/finished, WARN paused/latched/retrying/stopped, ERROR fault")

# Two hosts: the learner host measures its clock against the robot host's (ros_nodes.clock_offset).
CLOCK_PROBE = Topic("/clock_offset/probe", Header, COMMAND_QOS, COMMAND_QOS,
                    "the learner's clock probe: stamp t1 (its clock at sending), frame_id the probe's id")
CLOCK_REPLY = Topic("/clock_offset/reply", TimeReference, COMMAND_QOS, COMMAND_QOS,
                    "the robot host's answer, served by `sslrl up` there: time_ref t2 (the probe's arrival), "
                    "header.stamp t3 (the answer's sending), header.frame_id the probe's id, source the host name")

# Two hosts, --split remote-local (sslrl_core.remote): the actor acts on the robot host, the learner updates on the
# learner host. The payloads are sslrl_core.remote.wire messages (a JSON header and raw arrays, no pickle).
SPLIT_ITEMS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=256, reliability=ReliabilityPolicy.RELIABLE)
SPLIT_ITEMS = Topic("/split/items", UInt8MultiArray, SPLIT_ITEMS_QOS, SPLIT_ITEMS_QOS,
                    "the actor's stream to the learner host, each item numbered and sent again until acknowledged: "
                    "reset (first observation), step (action, reward, next observation, terminated, truncated), cut "
                    "(an episode ended by a fault or a stop), eval (returns the learner asked for)")
SPLIT_ACKS = Topic("/split/acks", UInt8MultiArray, COMMAND_QOS, COMMAND_QOS,
                   "the learner host's acknowledgements: the last item applied, its env steps and updates, and "
                   "gap (later items wait behind a lost one: the actor sends it again at once)")
SPLIT_POLICY = Topic("/split/policy", UInt8MultiArray, LATCHED_QOS, LATCHED_QOS,
                     "the learner host's policy for the actor, at most every policy_period_s: the run's agent "
                     "configuration, the actor network's weights (float16 by default), evaluation requests, finished")

TOPICS = [MOVE, GOAL, POSE, COMMAND_RESULT, PUMP_STATUS, DRIVER_STATUS, LATCH, TARGET, REWARD, TARGET_STATUS,
          TARGET_DEBUG,
          TARGET_MASK, CALIBRATION_DEBUG, RESET_OUTCOME, LEARNER_STATUS, CLOCK_PROBE, CLOCK_REPLY,
          SPLIT_ITEMS, SPLIT_ACKS, SPLIT_POLICY,
          *[t for cam in CAMERAS for t in (image_raw(cam), image_compressed(cam), image_small(cam), calibration(cam))]]
SERVICES = [PUMP, STOP, ARM_ESTOP, ARM_RELEASE, TARGET_FORGET, RESET, CALIBRATE, LEARNER_PAUSE, ESTOP, RESUME]


def stamp_to_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_to_str(stamp) -> str:
    return f"{int(stamp.sec)}.{int(stamp.nanosec):09d}"


def str_to_ns(text: str) -> int:
    sec, nsec = text.split(".")
    return int(sec) * 1_000_000_000 + int(nsec)


def markdown_table() -> str:
    """The README's interface table, generated from this module."""
    rows = ["| name | kind | type | QoS (pub / sub) | meaning |", "|---|---|---|---|---|"]

    def qos_name(q: QoSProfile) -> str:
        durability = "transient-local" if q.durability == DurabilityPolicy.TRANSIENT_LOCAL else "volatile"
        reliability = "reliable" if q.reliability == ReliabilityPolicy.RELIABLE else "best-effort"
        return f"{reliability} {durability} depth {q.depth}"

    for topic in TOPICS:
        kind = topic.type.__module__.split(".")[0]
        rows.append(f"| `{topic.name}` | topic | `{kind}/{topic.type.__name__}` | "
                    f"{qos_name(topic.qos_pub)} / {qos_name(topic.qos_sub)} | {topic.doc} |")
    for service in SERVICES:
        kind = service.type.__module__.split(".")[0]
        rows.append(f"| `{service.name}` | service | `{kind}/{service.type.__name__}` | - | {service.doc} |")
    return "\n".join(rows)
