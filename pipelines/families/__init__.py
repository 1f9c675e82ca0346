"""Family adapters: one package per family (``<family>/adapter.py`` defines ``FAMILY``), found by
name through ``pipelines.families.base.load_family``; the contract is ``base.Family``."""
