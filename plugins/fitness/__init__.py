"""Built-in fitness plugins."""
