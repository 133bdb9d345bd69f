"""Baselines without learning (DPPCP)."""
