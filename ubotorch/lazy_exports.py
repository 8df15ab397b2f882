"""Lazy exports of a package (PEP 562): a name is imported from its module on first use.

The one helper every package ``__init__`` that exports lazily uses (``ubotorch``,
``ubotorch.loop``, ``ubotorch.benchmarks``, ``kinematics``, ``simulators`` and its sub-packages).
It imports nothing but the standard library, so any layer may use it without loading the core.
"""
from importlib import import_module
from typing import Any, Callable, Dict, Iterable, List, Mapping, Tuple

__all__ = ["lazy_exports"]


def lazy_exports(package: str, modules: Mapping[str, Iterable[str]], namespace: Dict[str, Any]
                 ) -> Tuple[List[str], Callable[[str], Any], Callable[[], List[str]]]:
    """``__all__``, ``__getattr__`` and ``__dir__`` of a package that exports names lazily.

    Args:
        package: the package's ``__name__``.
        modules: submodule (relative to ``package``) -> the names it exports.
        namespace: the package's ``globals()``; a name, once imported, is bound there, so later
            look-ups skip ``__getattr__``.

    Returns:
        ``(__all__, __getattr__, __dir__)``, to be bound at the package's top level.

    Raises:
        ValueError: a name is listed under two modules.
    """
    where: Dict[str, str] = {}
    for module, names in modules.items():
        for name in names:
            if name in where:
                raise ValueError(f"modules: {name!r} is exported by both {where[name]!r} and {module!r}")
            where[name] = module
    exported = sorted(where)

    def __getattr__(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(f"{package}.{where[name]}"), name)
        namespace[name] = value
        return value

    def __dir__() -> List[str]:
        return sorted(set(namespace) | set(exported))

    return exported, __getattr__, __dir__
