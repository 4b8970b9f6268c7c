"""Subcommands of the ``decpomdp`` CLI, one module each (found automatically)."""
