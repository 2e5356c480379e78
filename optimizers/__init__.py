"""Optimiser plug-ins that tune the recovery observer's gains, and their fair comparison.

* :mod:`optimizers.base` -- the interface: :class:`Problem`, :class:`Optimizer`, :class:`Result`;
* :mod:`optimizers.registry` -- the plug-ins by name (``registry.names()``, ``registry.get``);
* :mod:`optimizers.problem` -- the training problem on randomised roads and the held-out test;
* :mod:`optimizers.comparison` -- a comparison's runs and the rows of its tables;
* :mod:`optimizers.reporting` -- its tables, captions and figures, written to files;
* :mod:`optimizers.compare` -- ``python -m optimizers.compare``: runs it, and the command.
"""

from optimizers import _startup

if _startup.running_command("optimizers", "optimizers.compare"):  # before the numerical imports
    _startup.start("compare")

from optimizers.base import BudgetExhausted, Optimizer, Problem, Result
from optimizers.registry import Registry, registry

__all__ = ["BudgetExhausted", "Optimizer", "Problem", "Registry", "Result", "registry"]
