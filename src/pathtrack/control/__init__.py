"""pathtrack.control."""
