"""pathtrack.planning."""
