"""The C back end: a printer for CasADi SX algorithms, a config, and Jinja2 templates."""
