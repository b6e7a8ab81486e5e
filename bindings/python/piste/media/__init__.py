"""Videos of matches (replays re-simulated and drawn by `piste.envs.render`), their clips, and the plots of a
run."""
