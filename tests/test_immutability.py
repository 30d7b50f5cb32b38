"""Parameters, states and records cross module boundaries as immutable pytrees: every
dataclass the package defines is frozen (a private parser's scratch state excepted), so a
value handed to a jitted function, or kept by a study, cannot change under it."""

import dataclasses
import importlib
import pkgutil

import turboelectric


def test_every_public_dataclass_is_frozen():
    seen, thawed = 0, []
    for info in pkgutil.walk_packages(turboelectric.__path__, "turboelectric."):
        if info.name.startswith("turboelectric.validation.pycycle"):
            continue  # the pyCycle oracle's models need the optional extra
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if (isinstance(obj, type) and dataclasses.is_dataclass(obj) and obj.__module__ == module.__name__
                    and not name.startswith("_")):
                seen += 1
                if not obj.__dataclass_params__.frozen:
                    thawed.append(f"{module.__name__}.{name}")
    assert seen > 50 and not thawed, thawed
