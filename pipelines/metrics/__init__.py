"""Metrics of each task family."""
