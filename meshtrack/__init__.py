"""meshtrack."""
