"""Hostile-input cases, one table per surface (``cases_*.py``); run by ``tests/test_hostile.py``."""
