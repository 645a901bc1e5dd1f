"""pathtrack.dynamics."""
