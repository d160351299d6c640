"""Evaluation: metrics (design §5), trials, tracking and tables."""
