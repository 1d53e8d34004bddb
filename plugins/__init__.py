"""Built-in floesim process plugins."""
