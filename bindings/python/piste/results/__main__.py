import sys

from piste.cli_results import standalone

sys.exit(standalone())
