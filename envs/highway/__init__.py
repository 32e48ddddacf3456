"""highway-env: its scene provider, its action adapter, and every patch on its objects."""
