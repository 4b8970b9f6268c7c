"""The library version (its own module, so that low layers can name it)."""

__version__ = "0.1.0"
