"""What a ROS bag holds, for ``objcomp-replay info BAG``: its kind, duration and every topic with
its message type and count, so a user can pick the ``import-bag`` topics without ROS tools.

``is_bag`` tells a bag from an episode recording: a ``.bag`` file, a rosbag2 folder or ``.db3``
file, or an ``.mcap`` without the episode config channel (a rosbag2 recording with MCAP storage;
an episode always has that channel).
"""

from __future__ import annotations

from pathlib import Path

from objcomp_replay.bags.reader import BagSource

EPISODE_CONFIG_TOPIC = "/objcomp/episode_config"  # recorders.topics.TOPIC_CONFIG


def is_bag(path: Path) -> bool:
    """True when ``path`` is a ROS bag rather than an episode recording (see the module doc)."""
    path = Path(path)
    if path.is_dir() or path.suffix in (".bag", ".db3"):
        return True
    if path.suffix != ".mcap" or not path.is_file():
        return False
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - a damaged file: the episode reader reports it properly
        return False
    if summary is None:
        return False
    return not any(c.topic == EPISODE_CONFIG_TOPIC for c in summary.channels.values())


def bag_listing(path: Path) -> list[str]:
    """Lines describing a bag: kind, damage, then one line per topic (type, messages)."""
    with BagSource(path) as source:
        topics = source.topics()
        lines = [f"bag      {source.path}", f"kind     {'ROS 1' if source.kind == 'ros1' else 'rosbag2'}",
                 f"topics   {len(topics)}"]
        width = max((len(t) for t in topics), default=0)
        for info in topics.values():
            lines.append(f"  {info.name:<{width}}  {info.msgtype:<36} {info.count:>6} messages")
        for problem in source.damage:
            lines.append(f"damaged  {problem}")
    return lines
