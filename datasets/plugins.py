"""Where a family's dataset code lives: the package ``datasets.<family>`` by default, or the package
that a dataset config names in ``dataset.package`` (a family kept outside this repository). Its
modules by convention: ``schema`` (registers the store schema), ``generate``
(``simulate_from_config(cfg) -> Path``), ``importer`` (``import_from_config(cfg) -> Path``)."""

from __future__ import annotations

from importlib import import_module
from types import ModuleType
from typing import Any

from core.errors import MissingModuleError


def dataset_package(dataset_cfg: Any) -> str:
    """The package of the family that ``dataset_cfg`` (the ``dataset`` config node) belongs to."""
    return str(dataset_cfg.get("package") or f"datasets.{dataset_cfg.family}")


def import_if_present(name: str) -> ModuleType | None:
    """The module ``name``, or None when it (or a package above it) does not exist; an import that
    fails inside the module still raises."""
    try:
        return import_module(name)
    except ModuleNotFoundError as err:
        if err.name is not None and name.startswith(err.name):
            return None
        raise


def family_module(dataset_cfg: Any, part: str) -> ModuleType:
    """``<package>.<part>`` of the dataset's family; a clear error when the family has none."""
    name = f"{dataset_package(dataset_cfg)}.{part}"
    module = import_if_present(name)
    if module is None:
        raise MissingModuleError(f"family '{dataset_cfg.family}' has no module {name} (a family's dataset package holds schema, "
                                  f"generate and importer modules)")
    return module


def family_function(dataset_cfg: Any, part: str, function: str):
    """The function ``function`` of ``<package>.<part>``; an error naming both when it is missing."""
    module = family_module(dataset_cfg, part)
    fn = getattr(module, function, None)
    if fn is None:
        raise AttributeError(f"{module.__name__} defines no {function}(cfg) for family '{dataset_cfg.family}'")
    return fn


def load_schema(family: str, package: str | None = None) -> None:
    """Register ``family``'s store schema by importing ``<package>.schema`` (default
    ``datasets.<family>``), unless it is registered already (a family outside this repository
    registers its own when its package is imported)."""
    from datasets.store.schema import is_registered

    if not is_registered(family):
        import_if_present(f"{package or f'datasets.{family}'}.schema")
