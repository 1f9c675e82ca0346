"""Perforation-risk family (papers/perforation-risk-detector): axial pushes into a thin film."""
