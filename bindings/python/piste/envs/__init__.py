"""The environments: one fencer (Gymnasium), a batch (SB3 VecEnv), both fencers (PettingZoo), a batch in
another process (shared memory), and the physics alone; `render` draws their pictures."""
