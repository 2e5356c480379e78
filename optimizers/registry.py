"""The registry of optimiser plug-ins, in the style of nevergrad's.

>>> from optimizers.registry import registry
>>> registry.names()
('random', 'ga', 'nelder-mead', 'ga+nelder-mead', 'cmaes', 'schedule', 'rl')

Add an optimiser by registering one class::

    from optimizers.base import Optimizer
    from optimizers.registry import registry

    @registry.register("my-method")
    class MyMethod(Optimizer):
        def search(self, problem, seed):
            ...

The built-in plug-ins are imported in one place, :mod:`optimizers.plugins`, the first time
the registry is asked anything.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from optimizers.base import Optimizer

__all__ = ["Registry", "registry"]

OptimizerClass = TypeVar("OptimizerClass", bound=type[Optimizer])

_NAME = re.compile(r"^[a-z0-9][a-z0-9+._-]*$")


class Registry:
    """Optimiser classes by name.

    Parameters
    ----------
    builtins : str, optional
        Module whose import registers the built-in plug-ins; imported lazily, once, before
        the first lookup or registration (so a user's class can never shadow a built-in).
    """

    def __init__(self, builtins: str | None = None) -> None:
        self._classes: dict[str, type[Optimizer]] = {}
        self._builtins = builtins
        self._loaded = builtins is None

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True  # first: the plug-ins register while this import runs
            importlib.import_module(self._builtins)

    def register(self, name: str) -> Callable[[OptimizerClass], OptimizerClass]:
        """Class decorator: register an :class:`~optimizers.base.Optimizer` under ``name``.

        Raises
        ------
        ValueError
            If ``name`` is taken or malformed (lower case, digits and ``+._-``), or the
            class is not an :class:`~optimizers.base.Optimizer` subclass.
        """
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"optimiser name must be lower case letters, digits and '+._-', "
                             f"got {name!r}")

        def decorator(cls: OptimizerClass) -> OptimizerClass:
            if not (isinstance(cls, type) and issubclass(cls, Optimizer)):
                raise ValueError(f"only Optimizer subclasses can be registered, got {cls!r} "
                                 f"for {name!r}")
            if not self._is_builtin(cls):
                # The built-ins first, so that a user's class cannot take their names. Not
                # for a built-in itself: importing one plug-in module directly
                # (``from optimizers.nelder_mead import NelderMead``) would import the
                # others, which import it, half made.
                self._load()
            if name in self._classes:
                raise ValueError(f"optimiser name {name!r} is already registered to "
                                 f"{self._classes[name].__module__}."
                                 f"{self._classes[name].__qualname__}")
            cls.name = name
            self._classes[name] = cls
            return cls

        return decorator

    def _is_builtin(self, cls: type) -> bool:
        package = (self._builtins or "").rpartition(".")[0]
        return bool(package) and cls.__module__.startswith(package + ".")

    def unregister(self, name: str) -> None:
        """Remove a registration (for tests and interactive sessions)."""
        self._load()
        if name not in self._classes:
            raise ValueError(self._unknown(name))
        del self._classes[name]

    def names(self) -> tuple[str, ...]:
        """Registered names: the built-ins in the order of their modules, then the rest in
        registration order.

        Not plain registration order: a test or user that imports one plug-in module
        directly (``from optimizers.cmaes import CMAES``) registers it after the ones its
        import triggers, which would reorder the built-ins.
        """
        self._load()
        modules = getattr(importlib.import_module(self._builtins), "BUILTIN_MODULES", ()) \
            if self._builtins else ()
        order = {module: i for i, module in enumerate(modules)}
        ranked = sorted(enumerate(self._classes.items()),
                        key=lambda item: (order.get(item[1][1].__module__, len(order)),
                                          item[0]))
        return tuple(name for _, (name, _cls) in ranked)

    def get(self, name: str) -> type[Optimizer]:
        """The class registered under ``name``; ValueError listing the names if unknown."""
        self._load()
        if name not in self._classes:
            raise ValueError(self._unknown(name))
        return self._classes[name]

    def create(self, name: str, **options: Any) -> Optimizer:
        """An instance of the optimiser ``name`` with these options."""
        return self.get(name)(**options)

    def _unknown(self, name: str) -> str:
        return f"unknown optimiser {name!r}; registered: {', '.join(self._classes) or 'none'}"

    def __contains__(self, name: object) -> bool:
        self._load()
        return name in self._classes

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())


#: The registry of this package; the built-in plug-ins come from :mod:`optimizers.plugins`.
registry = Registry(builtins="optimizers.plugins")
