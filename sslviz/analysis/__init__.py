"""Pure functions over engine results: scoring against a truth."""
