"""piste on a Ray cluster: scenario grids, tournaments and evaluations, with the same results bit for
bit as the same work on one machine (docs/distributed.md).

    import piste.distributed as pd
    res = pd.run_grid("scenarios/paper/algorithms.toml", "runs/algorithms", address="auto")
    print(res.summary())
    pd.tournament(["a.zip", "b.zip", "stationary"], episodes=40, out="tour", address="auto")
    pd.evaluate("a.zip", "stationary", episodes=200, address="auto")

`address=None` starts an embedded Ray instance for the call and stops it after; "auto" joins the
cluster `ray start` runs on this machine, "HOST:PORT" a head node elsewhere. A notebook that called
`ray.init` itself keeps its instance: piste uses it and leaves it running. Ray comes with the
`ray` extra (`pip install 'piste[ray]'`); this module imports without it and says so when called.
"""

from piste.distributed.cluster import DistributedError, session
from piste.distributed.grid import CellOutcome, GridResult, run_grid
from piste.distributed.matches import evaluate, tournament

__all__ = ["CellOutcome", "DistributedError", "GridResult", "evaluate", "run_grid", "session", "tournament"]
