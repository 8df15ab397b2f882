"""A small registry of acquisition classes by name, for plug-ins and the BO loop.

>>> @register_acquisition("my-acq")
... class MyAcquisition(nn.Module): ...

``build_acquisition`` constructs any registered class (or a user's class or factory) from a
common context, passing each constructor only the arguments it declares, so EI
``(model, best_f, maximize)``, UCB ``(model, beta)`` and UEI ``(model, best_f, transform)`` all
build from the same call.

Plug-ins register on import: ``load_plugin("my_pkg.acquisitions")`` or
``load_plugin("path/to/my_acquisitions.py")`` imports a user's module (the CLI's ``--plugin``),
and ``load_entry_point_plugins()`` loads the installed packages' ``ubotorch.acquisitions``
entry points. Loading the same plug-in twice is harmless: a module is imported once and
registering the same object under the same name again is a no-op.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import os
import sys
from types import ModuleType
from typing import Any, Callable, Dict, List, Set, Tuple, Union

from torch import nn

__all__ = [
    "register_acquisition",
    "unregister_acquisition",
    "get_acquisition",
    "available_acquisitions",
    "build_acquisition",
    "load_plugin",
    "load_entry_point_plugins",
    "ENTRY_POINT_GROUP",
]

#: The entry-point group packages use to ship acquisitions (``[project.entry-points."ubotorch.acquisitions"]``).
ENTRY_POINT_GROUP = "ubotorch.acquisitions"

_REGISTRY: Dict[str, Callable[..., nn.Module]] = {}
_LOADED_ENTRY_POINTS: Set[Tuple[str, str, str]] = set()  # (group, name, value) already loaded


def _qualified(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


def register_acquisition(
    name: str, override: bool = False
) -> Callable[[Callable[..., nn.Module]], Callable[..., nn.Module]]:
    """Decorator registering a class (or factory) under ``name`` (case-insensitive).

    Registering the same object under the same name again is a no-op (re-importing a plug-in);
    another object under a taken name is a collision.

    Args:
        name: non-empty registry name.
        override: replace an existing entry instead of raising (e.g. re-running a notebook cell).

    Raises:
        ValueError: if ``name`` is empty, or already registered to another object and not ``override``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    key = name.lower()

    def decorator(factory: Callable[..., nn.Module]) -> Callable[..., nn.Module]:
        if not callable(factory):
            raise TypeError(f"register_acquisition({name!r}) needs a class or factory, got {factory!r}")
        existing = _REGISTRY.get(key)
        if existing is not None and existing is not factory and not override:
            raise ValueError(
                f"acquisition name {name!r} is already registered to {_qualified(existing)}; "
                f"cannot register {_qualified(factory)} under it (pick another name or pass override=True)"
            )
        _REGISTRY[key] = factory
        return factory

    return decorator


def unregister_acquisition(name: str) -> Callable[..., nn.Module]:
    """Remove ``name`` from the registry and return what it held (KeyError if unknown)."""
    get_acquisition(name)
    return _REGISTRY.pop(str(name).lower())


def get_acquisition(name: str) -> Callable[..., nn.Module]:
    """The class (or factory) registered under ``name`` (case-insensitive).

    Raises:
        KeyError: naming the unknown name and listing the registered ones.
    """
    try:
        return _REGISTRY[str(name).lower()]
    except KeyError:
        raise KeyError(f"unknown acquisition {name!r}; registered: {', '.join(available_acquisitions())}") from None


def available_acquisitions() -> List[str]:
    """Sorted registered names."""
    return sorted(_REGISTRY)


def build_acquisition(acquisition: Union[str, Callable[..., nn.Module]], **context: Any) -> nn.Module:
    """Construct an acquisition from a name, class or factory and a context of keyword arguments.

    Only the context entries that the constructor declares are passed (all of them if it takes
    ``**kwargs``); e.g. context = {model, best_f, transform, maximize, beta}.
    """
    factory = get_acquisition(acquisition) if isinstance(acquisition, str) else acquisition
    if not callable(factory):
        raise TypeError(f"acquisition must be a registered name, a class or a factory, got {acquisition!r}")
    parameters = inspect.signature(factory).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return factory(**context)
    return factory(**{k: v for k, v in context.items() if k in parameters})


def _is_file_spec(spec: str) -> bool:
    return spec.endswith(".py") or os.sep in spec or (os.altsep is not None and os.altsep in spec)


def _load_file(spec: str) -> ModuleType:
    path = os.path.realpath(os.path.expanduser(spec))
    if not os.path.isfile(path):
        raise FileNotFoundError(f"plugin {spec!r}: no such file ({path})")
    stem = os.path.splitext(os.path.basename(path))[0]
    digest = hashlib.sha1(path.encode()).hexdigest()[:10]
    # One module name per file: loading the same file again returns the module already imported.
    module_name = f"ubotorch_plugin_{stem.replace('-', '_')}_{digest}"
    if module_name in sys.modules:
        return sys.modules[module_name]
    loader_spec = importlib.util.spec_from_file_location(module_name, path)
    if loader_spec is None or loader_spec.loader is None:
        raise ImportError(f"plugin {spec!r}: cannot import {path} as a Python module")
    module = importlib.util.module_from_spec(loader_spec)
    sys.modules[module_name] = module
    try:
        loader_spec.loader.exec_module(module)
    except BaseException as error:
        del sys.modules[module_name]
        raise ImportError(f"plugin {spec!r}: importing {path} raised {type(error).__name__}: {error}") from error
    return module


def load_plugin(spec: str) -> ModuleType:
    """Import a user's module of acquisitions, which register themselves on import.

    Args:
        spec: a dotted module path (``"my_pkg.acquisitions"``, importable from ``sys.path``) or
            the path of a Python file (``"path/to/acq.py"``; anything ending in ``.py`` or
            containing a path separator).

    Returns:
        The imported module (the same object when loaded again: a module is imported once).

    Raises:
        FileNotFoundError: the file does not exist.
        ImportError: the module is not found, or importing it raised (the original error is chained);
            both messages name ``spec``.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"plugin must be a module path or a .py file, got {spec!r}")
    spec = spec.strip()
    if _is_file_spec(spec):
        return _load_file(spec)
    try:
        return importlib.import_module(spec)
    except ModuleNotFoundError as error:
        if error.name is not None and spec != error.name and not spec.startswith(error.name + "."):
            # The plug-in exists but one of ITS imports is missing.
            raise ImportError(f"plugin {spec!r}: importing it raised ModuleNotFoundError: {error}") from error
        raise ImportError(
            f"plugin {spec!r}: no module named {error.name!r} (not on sys.path; pass a path/to/file.py instead?)"
        ) from error
    except Exception as error:
        raise ImportError(f"plugin {spec!r}: importing it raised {type(error).__name__}: {error}") from error


def load_entry_point_plugins(group: str = ENTRY_POINT_GROUP) -> List[str]:
    """Load every installed package's entry point in ``group``, each at most once per process.

    An entry point may name a module (``name = "pkg.acquisitions"``, which registers on import)
    or an object (``name = "pkg.acquisitions:MyAcq"``), which is then registered under the entry
    point's name unless it is already registered there.

    Returns:
        The names of the entry points loaded by this call (not those loaded before).

    Raises:
        ImportError: naming the entry point (and its distribution) whose loading failed.
    """
    loaded = []
    for entry_point in importlib.metadata.entry_points(group=group):
        key = (group, entry_point.name, entry_point.value)
        if key in _LOADED_ENTRY_POINTS:
            continue
        dist = getattr(getattr(entry_point, "dist", None), "name", None) or "?"
        try:
            obj = entry_point.load()
        except Exception as error:
            raise ImportError(
                f"entry point {entry_point.name!r} = {entry_point.value!r} (group {group!r}, distribution "
                f"{dist!r}) failed to load: {type(error).__name__}: {error}"
            ) from error
        if not isinstance(obj, ModuleType):
            if _REGISTRY.get(entry_point.name.lower()) is not obj:
                register_acquisition(entry_point.name)(obj)
        _LOADED_ENTRY_POINTS.add(key)
        loaded.append(entry_point.name)
    return loaded
