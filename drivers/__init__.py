"""Hardware edges of the ground station: radio links and motion-capture sources."""
