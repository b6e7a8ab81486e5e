"""Independent builds of piste's models, for the physics oracles of the tests (one module per sport)."""
