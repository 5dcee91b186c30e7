"""Pure control core: references, the L1 adaptive module, the MPC and the per-vehicle controller."""
