"""pathtrack.sim."""
