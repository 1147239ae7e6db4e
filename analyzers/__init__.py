"""Statistics and plots over episode tables and counterfactual tables.

Entry points for notebooks: ``analyzers.compare.compare_directory(DIR)`` (everything `compare`
prints, as data frames), ``analyzers.rewards.reward_summary``, ``analyzers.significance
.significance_tests``, ``analyzers.decisions.agreement_matrix`` / ``finished_early``, and the
figures in ``analyzers.plots``. Modules are imported on use, so ``import analyzers`` stays cheap.
"""
