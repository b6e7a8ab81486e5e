import sys

from piste.cli.results import standalone

sys.exit(standalone())
