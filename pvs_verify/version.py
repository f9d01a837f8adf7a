"""The version of pvs-verify (the same number as in pyproject.toml; a test keeps them equal)."""

__version__ = "0.1.0"
