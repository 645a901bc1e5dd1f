"""Constructor arguments kept for rebuilding: what lets a saved run name its path.

A path built in code (``PolarCircle(center=[0.4, 0], radius=0.1)``) has to be written
into a run file as the ``[path]`` table of an experiment file, so that ``pathtrack
play`` can rebuild it. The classes keep the arguments of their outermost constructor
call (not the attributes, which are normalised: ``FrenetCurve`` keeps no ``normal``).
"""

from __future__ import annotations

import functools
import inspect
from typing import Any


class KeepsArguments:
    """Records the arguments each instance was constructed with, in ``_arguments``."""

    _arguments: dict[str, Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is None:
            return
        signature = inspect.signature(init)

        @functools.wraps(init)
        def keeping(self: Any, *args: Any, **kwargs: Any) -> None:
            if "_arguments" not in self.__dict__:  # the outermost call: the user's
                bound = signature.bind(self, *args, **kwargs)
                self.__dict__["_arguments"] = dict(list(bound.arguments.items())[1:])
            init(self, *args, **kwargs)

        cls.__init__ = keeping  # type: ignore[misc]

    @property
    def arguments(self) -> dict[str, Any]:
        """The arguments this object was constructed with (defaults left out)."""
        return dict(self.__dict__.get("_arguments", {}))
