"""`python -m cosim.cli ...`, the same as the `cogmech` command."""

import sys

from cosim.cli import main

sys.exit(main())
