"""Fake processes for the runtime tests (python -m fakes.NAME with tests/ on PYTHONPATH)."""
