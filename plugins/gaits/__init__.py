"""Built-in gaits plugins."""
