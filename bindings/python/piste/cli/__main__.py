"""`python -m piste.cli`: the `piste` command."""

import sys

from piste.cli import main

sys.exit(main())
