"""The paper's experiments as code: suites, protocols, rollouts in the model, and the report.

``experiments`` names the three experiments and runs them (physics: closed-loop pybullet
episodes; model: every method rolled out in the POMDP from recorded initial scenes,
``model_rollout`` with the truth from ``ground_truth``); ``report`` writes their figures and tables.
The command is ``objcomp-replay reproduce``.
"""
