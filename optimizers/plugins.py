"""The one place that imports the built-in optimiser plug-ins (each registers itself).

The order of :data:`BUILTIN_MODULES` is the order of
:meth:`optimizers.registry.Registry.names`, the floor first. An integrator adding a
built-in (``rl``) adds its module here.
"""

import importlib

BUILTIN_MODULES = (
    "optimizers.random_search",
    "optimizers.ga",
    "optimizers.nelder_mead",
    "optimizers.ga_nelder_mead",
    "optimizers.cmaes",
    "optimizers.schedule",
    "optimizers.rl",
)

for _module in BUILTIN_MODULES:
    importlib.import_module(_module)
