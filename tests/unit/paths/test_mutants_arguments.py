"""KeepsArguments: the recorded constructor arguments (mutation testing, issue 15).

The classes are defined inside the tests so that ``__init_subclass__`` runs under them.
"""

from __future__ import annotations

from pathtrack.paths._arguments import KeepsArguments


def test_the_outermost_constructor_call_is_recorded_without_defaults():
    class Base(KeepsArguments):
        def __init__(self, a, b=2, *, c=None):
            self.total = a + b + (c or 0)

    class Sub(Base):
        def __init__(self, a, d=1):
            super().__init__(a, c=d)

    class Plain(Base):  # no __init__ of its own: Base's is recorded
        pass

    assert Base(1, c=4).arguments == {"a": 1, "c": 4}
    assert Base(1, 5).total == 6
    sub = Sub(5, d=3)
    assert sub.arguments == {"a": 5, "d": 3}  # not Base's (a=5, c=3)
    assert sub.total == 10
    assert Plain(7, b=1).arguments == {"a": 7, "b": 1}
    assert Sub.__init__.__name__ == "__init__" and Sub.__init__.__wrapped__ is not None
    copy = sub.arguments
    copy["a"] = 0
    assert sub.arguments["a"] == 5  # a copy
