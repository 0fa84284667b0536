"""vsim from Python: scenes, worlds, NumPy arrays, plans and pictures.

The classes and functions are those of the Rust extension ``vsim._vsim`` (crate
``crates/python``); see the README for a tour.
"""

from ._vsim import (
    DivergedError,
    Error,
    SceneError,
    World,
    __version__,
    dict_to_toml,
    plan_text,
)

__all__ = [
    "DivergedError",
    "Error",
    "SceneError",
    "World",
    "__version__",
    "dict_to_toml",
    "plan_text",
]
