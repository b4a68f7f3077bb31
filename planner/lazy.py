"""A package's public surface imported on first use (PEP 562), so importing one module does not load the rest."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module


def lazy_surface(table: Mapping[str, str], package: str) -> Callable[[str], object]:
    """The module ``__getattr__`` of ``package`` that imports each name of ``table`` from its module.

    Args:
        table: public name -> the module that defines it.
        package: the package's ``__name__`` (for the AttributeError of a name not in ``table``).

    Returns:
        ``__getattr__`` for the package's ``__init__``: ``__getattr__ = lazy_surface(_SURFACE, __name__)``.
    """

    def __getattr__(name: str) -> object:
        module = table.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(import_module(module), name)

    return __getattr__
