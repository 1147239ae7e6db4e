"""One codec per message family of the episode recording, each holding both directions (dataclass
-> ROS 2 message dict, decoded message -> dataclass). The topic table is ``recorders/topics.py``;
``recorders/episode_messages.py`` assembles whole steps."""
