"""betty_bridge."""
