"""betty_vision."""
