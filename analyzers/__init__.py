"""Statistics and plots over episode tables and counterfactual tables.

Entry points for notebooks: ``analyzers.compare.compare_directory(DIR)`` (everything `compare`
prints, as data frames), ``analyzers.rewards.reward_summary``, ``analyzers.paired
.paired_analysis`` (the paired tests where methods share scenes), ``analyzers.significance
.significance_tests`` (the paper's unpaired tests), ``analyzers.decisions.agreement_matrix`` / ``finished_early``, and the
figures in ``analyzers.plots``. Modules are imported on use, so ``import analyzers`` stays cheap.
"""
