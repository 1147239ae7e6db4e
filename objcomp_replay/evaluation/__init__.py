"""Evaluation code: everything that reads hidden truth (the simulator's body masks, label images).

It sits above the pipeline (perception, belief, planning, the step core, sim, sources, replay)
and the pipeline never imports it (``pyproject.toml``'s import contracts), so no decision can
depend on it:

``evaluation.labels``          a belief scored against ground-truth object labels (patch truth,
                               probability on the true composition, pairwise Brier score)
``evaluation.grasp_trials``    the planner's grasp on true visible points, executed in the physics
``evaluation.training_pairs``  the labelled pairs the pair model is trained on (rendered scenes,
                               OSD frames)

Nothing is imported here eagerly: the grasp trials load the simulator.
"""
