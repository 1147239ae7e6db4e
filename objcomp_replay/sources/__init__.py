"""Frame and outcome sources: where an episode's frames and what happened after each decision come
from, for the one step loop (``episode.loop.run_loop``).

=====================  ======================================================================
``sources.rosbag``      ROS 1 bags and rosbag2 recordings (paired colour, depth, camera info)
``sources.bag_import``  a bag + its sidecar -> an episode MCAP (``import-bag``, ``import_bag``)
``sources.folder``      a folder of RGB and depth PNG sequences with intrinsics (``import-frames``)
``sources.osd``         the OSD / mOSD PNG frames (real Kinect v1 data with object labels)
``sources.outcomes``    outcomes of a recorded session: the sidecar's rows, or none
``sources.importer``    a frame source + an outcome source -> an episode MCAP (every import)
``sources.recorded``    what recorded sources share: no sim state, the walk over indexed frames
=====================  ======================================================================

No source imports the simulator (``pyproject.toml``'s import contracts hold it): the simulated
world's frame and outcome sources are ``objcomp_replay.sim.sources``, a layer above. Nothing is
imported here eagerly, so a source loads only what it reads.
"""
