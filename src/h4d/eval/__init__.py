"""Evaluation: metrics (REFERENCE.md conventions), trained-model loading, task runners."""
