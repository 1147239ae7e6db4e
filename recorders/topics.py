"""The recording's topic table, in one place: every topic of an episode MCAP, its ROS 2 message
type, the order the messages of one step are written, the frames they are stamped in, and the
topics a complete step must hold. Writer (``mcap_recorder``), reader (``replay.reader``) and the
codecs (``recorders.codecs``) all take topics from here."""

from __future__ import annotations


# topic -> ROS 2 type, in the order the messages of one step are written
TOPIC_CONFIG = "/objcomp/episode_config"
TOPIC_RGB = "/camera/color/image_raw"
TOPIC_DEPTH = "/camera/depth/image_raw"
TOPIC_DEPTH_EXACT = "/camera/depth/image_exact"
TOPIC_INFO = "/camera/color/camera_info"
TOPIC_POSE = "/camera/pose"
TOPIC_FRAME = "/objcomp/frame"
TOPIC_PATCHES = "/objcomp/patches"
TOPIC_CONNECTIONS = "/objcomp/connections"
TOPIC_BELIEF = "/objcomp/belief"
TOPIC_HYPOTHESES = "/objcomp/hypotheses"
TOPIC_ACTION_VALUES = "/objcomp/action_values"
TOPIC_DECISION = "/objcomp/decision"
TOPIC_OUTCOME = "/objcomp/outcome"
TOPIC_HISTORY = "/objcomp/history"
TOPIC_SIM_STATE = "/objcomp/sim_state"
TOPIC_STEP_INFO = "/objcomp/step_info"
TOPIC_STEP_END = "/objcomp/step_end"
TOPIC_SUMMARY = "/objcomp/episode_summary"

TOPIC_TYPES: dict[str, str] = {
    TOPIC_CONFIG: "objcomp_msgs/msg/EpisodeConfig",
    TOPIC_RGB: "sensor_msgs/msg/Image",
    TOPIC_DEPTH: "sensor_msgs/msg/Image",
    TOPIC_DEPTH_EXACT: "sensor_msgs/msg/Image",
    TOPIC_INFO: "sensor_msgs/msg/CameraInfo",
    TOPIC_POSE: "geometry_msgs/msg/TransformStamped",
    TOPIC_FRAME: "objcomp_msgs/msg/FrameInfo",
    TOPIC_PATCHES: "objcomp_msgs/msg/Patches",
    TOPIC_CONNECTIONS: "objcomp_msgs/msg/Connections",
    TOPIC_BELIEF: "objcomp_msgs/msg/Belief",
    TOPIC_HYPOTHESES: "objcomp_msgs/msg/Hypotheses",
    TOPIC_ACTION_VALUES: "objcomp_msgs/msg/ActionValues",
    TOPIC_DECISION: "objcomp_msgs/msg/Decision",
    TOPIC_OUTCOME: "objcomp_msgs/msg/Outcome",
    TOPIC_HISTORY: "objcomp_msgs/msg/GraspHistory",
    TOPIC_SIM_STATE: "objcomp_msgs/msg/SimState",
    TOPIC_STEP_INFO: "objcomp_msgs/msg/StepInfo",
    TOPIC_STEP_END: "objcomp_msgs/msg/StepEnd",
    TOPIC_SUMMARY: "objcomp_msgs/msg/EpisodeSummary",
}

WORLD_FRAME = "world"
CAMERA_FRAME = "camera_color_optical_frame"

# what a complete step must hold (outcome only when something was executed)
REQUIRED_STEP_TOPICS = (TOPIC_RGB, TOPIC_DEPTH, TOPIC_INFO, TOPIC_FRAME, TOPIC_PATCHES,
                        TOPIC_CONNECTIONS, TOPIC_BELIEF, TOPIC_HYPOTHESES, TOPIC_ACTION_VALUES,
                        TOPIC_DECISION, TOPIC_HISTORY, TOPIC_SIM_STATE, TOPIC_STEP_INFO)
