"""Evaluation: metrics, trials, the report and the demo."""
