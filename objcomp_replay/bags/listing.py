"""What a ROS bag holds, for ``objcomp-replay info BAG``: its kind and every topic with
its message type and count, so a user can pick the ``import-bag`` topics without ROS tools.

``is_bag`` tells a bag from an episode recording: a ``.bag`` file, a rosbag2 folder (it holds
``metadata.yaml``) or a bare ``.db3`` file. A bare ``.mcap`` is read as an episode (give a
rosbag2 recording's folder to list it): an MCAP that is not an episode stays an error there, so
a wrong file is never taken for something else silently.
"""

from __future__ import annotations

from pathlib import Path

from objcomp_replay.bags.reader import BagSource


def is_bag(path: Path) -> bool:
    """True when ``path`` is a ROS bag rather than an episode recording (see the module doc)."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file()
    return path.is_file() and path.suffix in (".bag", ".db3")


def bag_listing(path: Path) -> tuple[list[str], list[str]]:
    """(lines describing a bag: kind, then one line per topic with type and message count;
    what of a damaged bag could not be read)."""
    with BagSource(path) as source:
        topics = source.topics()
        lines = [f"bag      {source.path}", f"kind     {'ROS 1' if source.kind == 'ros1' else 'rosbag2'}",
                 f"topics   {len(topics)}"]
        width = max((len(t) for t in topics), default=0)
        for info in topics.values():
            lines.append(f"  {info.name:<{width}}  {info.msgtype:<36} {info.count:>6} messages")
        return lines, list(source.damage)
