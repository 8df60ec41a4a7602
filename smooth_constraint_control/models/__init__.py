"""The robot models."""
