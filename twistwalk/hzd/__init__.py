"""Under-actuated RABBIT (point feet): model, impact map, HZD gait design and verification."""
