"""Statistics and plots over episode tables and counterfactual tables."""
