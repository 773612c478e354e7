"""sffaudit: explainable driving-safety review with Safety Force Field and RSS.

`sffaudit.load(path)` and `sffaudit.audit(path_or_log)` (`sffaudit.api`) are resolved on first
use, so that `import sffaudit` loads neither numba nor pandas nor torch.
"""

from typing import Any

from sffaudit import jit as _jit

_jit.configure()

__version__ = "0.1.0"
__all__ = ["__version__", "audit", "load"]


def __getattr__(name: str) -> Any:
    """`load` and `audit` from `sffaudit.api`, imported on first use (PEP 562)."""
    if name in ("load", "audit"):
        import importlib

        return getattr(importlib.import_module("sffaudit.api"), name)
    raise AttributeError(f"module 'sffaudit' has no attribute {name!r}")
