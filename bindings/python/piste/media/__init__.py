"""Pictures and videos of matches, and the plots of a run."""
