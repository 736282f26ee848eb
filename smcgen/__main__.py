"""`python -m smcgen`: the same command line as `smcgen`."""

import sys

from smcgen.cli import main

if __name__ == "__main__":  # importing the module (a docs tool does) runs nothing
    sys.exit(main())
