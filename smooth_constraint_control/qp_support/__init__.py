"""QP solver helpers."""
