"""Who plays a side: names resolved to the engine's players, checkpoints exported as actor files, and
opponents written in Python."""
