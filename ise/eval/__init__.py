"""Evaluation: metrics (SPEC §5), trials, tracking and tables."""
