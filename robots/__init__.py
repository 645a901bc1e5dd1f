"""URDFs shipped with pathtrack (installed as the package pathtrack.robots_data)."""
