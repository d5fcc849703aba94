"""Built-in optimisers plugins."""
