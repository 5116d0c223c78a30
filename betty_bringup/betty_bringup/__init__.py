"""betty_bringup."""
