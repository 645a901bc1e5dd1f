"""Experiment-file text the tests share: the paper's case, tables to append to it."""

#: The paper's case (planar2, the circle, the start): the base of the test experiment files.
PAPER_TOML = """
[robot]
name = "planar2"
[path]
type = "polar"
center = [0.4, 0.0]
radius = 0.1
[start]
q = [-0.5, 1.2]
"""
