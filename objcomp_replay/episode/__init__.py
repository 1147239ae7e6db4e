"""The sim-free step core: one decision step (``episode.step``), the one step loop every episode
and import runs (``episode.loop``) and which pair model perceived an episode
(``episode.pair_model_choice``).

Nothing here imports the simulator (``pyproject.toml``'s import contracts hold it): the
simulated episode and its batches are ``objcomp_replay.sim.runner`` and ``sim.batch``, a layer
above, so importing or replaying a real session never loads pybullet.
"""
