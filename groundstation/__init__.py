"""Ground station for Crazyflie teams in tight vertical formations."""
