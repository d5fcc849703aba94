"""Built-in robots plugins."""
