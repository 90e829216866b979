"""jbox: a 2D DEM of a crimped tow plaited into a J-box.

The Python API (see :mod:`plaiting.api`)::

    import plaiting
    res = plaiting.run("scenarios/scaled_box.toml", out="d.h5", set={"jbox.width_m": 0.2})
    m = plaiting.analyse("d.h5")
    data = plaiting.load_run("d.h5")
    plaiting.sweep("scenarios/sweeps/variants.toml", out="sweep_dir")

Names are resolved on first use, so ``import plaiting`` loads no numerical library.
"""

from __future__ import annotations

from plaiting import startup as _startup

_startup.install_if_program()  # Ctrl-C from the program's first line (see plaiting.startup)

_API = ("run", "analyse", "load_run", "sweep", "load_model", "Analysis", "RunData", "Frame")
__all__ = [*_API, "Simulation", "InputError", "StabilityError", "__version__"]


def __getattr__(name: str):
    if name in _API:
        from plaiting import api

        return getattr(api, name)
    if name == "Simulation":
        from plaiting.sim.simulation import Simulation

        return Simulation
    if name in ("InputError", "StabilityError"):
        from plaiting import errors

        return getattr(errors, name)
    if name == "__version__":
        from plaiting.provenance import jbox_version

        return jbox_version()
    raise AttributeError(f"module 'plaiting' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *__all__])
