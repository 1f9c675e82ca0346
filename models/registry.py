"""The registry of networks (a config's ``model.net.name`` chooses one); the class is ``core.registry``."""

from __future__ import annotations

from core.registry import Registry

NETS: Registry = Registry("network")
