"""Evaluation of finished runs: metrics and plots (master side, never bundled)."""
