"""betty_sim."""
