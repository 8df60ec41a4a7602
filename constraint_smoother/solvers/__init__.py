"""Solver machinery."""
