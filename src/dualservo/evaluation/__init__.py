"""Evaluation against simulator truth: metrics, randomized trials, reports (never in the control loop)."""
