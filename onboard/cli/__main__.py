"""`python -m onboard.cli` runs the `racer` command."""

import sys

from onboard.cli import main

sys.exit(main())
