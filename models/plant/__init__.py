"""The simulated world: N Crazyflies with rate controllers, motors and truth aerodynamics."""
