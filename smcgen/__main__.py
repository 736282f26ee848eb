"""`python -m smcgen`: the same command line as `smcgen`."""

import sys

from smcgen.cli import main

sys.exit(main())
