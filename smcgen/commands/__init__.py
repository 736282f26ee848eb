"""The command line, one module per flow; `smcgen.cli` composes them."""
