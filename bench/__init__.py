"""Benchmarks of piste's Python interfaces against a peer written the usual way (`make bench`)."""
