"""Experiments: the paper's scenarios, the loop that runs them, metrics, plots and videos."""
