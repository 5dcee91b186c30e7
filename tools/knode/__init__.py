"""Training tools of the KNODE-DW residual (torch is imported only under tools/)."""
