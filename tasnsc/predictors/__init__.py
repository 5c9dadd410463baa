"""Predictors (placeholder)."""
