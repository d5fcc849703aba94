"""A plugin that cannot be imported (it needs a module nobody has)."""

import gaitlab_missing_dependency  # noqa: F401
