"""Frame and outcome sources: where an episode's frames and what happened after each decision come
from, for the one step loop (``episode.loop.run_loop``).

=====================  ======================================================================
``sources.sim``         the pybullet world: rendered frames, executed grasps (imports pybullet)
``sources.rosbag``      ROS 1 bags and rosbag2 recordings (paired colour, depth, camera info)
``sources.folder``      a folder of RGB and depth PNG sequences with intrinsics (``import-frames``)
``sources.osd``         the OSD / mOSD PNG frames (real Kinect v1 data with object labels)
``sources.outcomes``    outcomes of a recorded session: the sidecar's rows, or none
``sources.importer``    a frame source + an outcome source -> an episode MCAP (every import)
``sources.recorded``    what recorded sources share: no sim state, the walk over indexed frames
=====================  ======================================================================

Nothing is imported here eagerly: importing a real session must not load the simulator, and the
bag sources must not load before ``objcomp_replay.bags`` has.
"""
