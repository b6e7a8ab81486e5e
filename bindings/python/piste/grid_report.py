"""The grid's report page; it lives in `piste.report.grid` (this name stays for old imports)."""

import sys

from piste.report import grid

sys.modules[__name__] = grid
