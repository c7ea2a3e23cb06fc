"""The view's channel names. Where a recording (``sslrl.recording.topics``) has the same quantity, the view uses
the bag's topic name and field layout (``/sslrl/reward`` ``.data``, ``/sslrl/pose`` ``.point.x``...), so that one
Foxglove layout shows a live run and a recorded bag alike. The rest exists only live."""

from __future__ import annotations

from sslrl.recording import topics as bag

CAMERAS = ("top", "front")


def camera_image(camera: str) -> str:
    """The learner's view of the camera: its small frames as JPEG live (or the raw stream, camera_stream=raw),
    the observation frame (rgb8) in a recording."""
    return bag.image_topic(camera)


# Shared with recordings (same name, same fields).
POSE = bag.POSE            # {header, point: {x, y, z}} metres, uarm_base
TARGET = bag.TARGET        # {header, point: {x, y, z}}
REWARD = bag.REWARD        # {data}: the reward of each step
DISTANCE = bag.DISTANCE    # {data}: tool-target distance, metres
SUCCESS = bag.SUCCESS      # {data}: bool
ACTION = bag.ACTION        # {data: [ax, ay, az]} in [-1, 1]
EPISODE = bag.EPISODE      # {data: "reset" | "truncated"}

# Live only.
TARGET_DEBUG = "/target/debug_image"            # JPEG of the target node's annotated frame
CALIBRATION_DEBUG = "/calibration/debug_image"  # JPEG of the last calibration tag detection
TARGET_MASK = "/target/mask_image"              # JPEG of the colour detector's mask on the target camera
SCENE = "/sslrl/scene"                          # foxglove.SceneUpdate in uarm_base
EPISODE_RETURN = "/sslrl/episode_return"        # {data}: return of each finished episode
STEP_PERIOD = "/sslrl/step_period"              # {data}: seconds between the learner's moves
LEARNER = "/sslrl/learner"                      # learner status
HEALTH = "/sslrl/health"                        # which nodes run, topic rates
DRIVER = "/sslrl/driver"                        # the driver's status (connection, faults, stop state)
TARGET_STATUS = "/sslrl/target_status"          # {found, held, message}: "no target: <reason>" when refused
OPERATOR_LOG = "/sslrl/operator"                # every service call made from the view, with its answer

IMAGE_TOPICS = (*(camera_image(c) for c in CAMERAS), TARGET_DEBUG, CALIBRATION_DEBUG, TARGET_MASK)

# The view's services (the Foxglove "Service Call" panel): name -> what it does.
SERVICES = {
    "/sslrl/estop": "emergency stop: arm stopped, learner paused",
    "/sslrl/resume": "release the stop and resume the learner",
    "/sslrl/pump_off": "suction pump off",
    "/sslrl/home": "arm to the home (start) pose",
    "/sslrl/reset": "the automatic reset (pick, drop, re-detect, start pose)",
    "/sslrl/pause_learner": "pause the learner (no moves until resumed)",
    "/sslrl/resume_learner": "resume the learner",
}
