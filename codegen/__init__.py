"""Derived expressions + controller -> C sources and headers."""
