"""Figures (placeholder while being written)."""
