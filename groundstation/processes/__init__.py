"""The processes of the ground-station graph (docs/runtime.md): bus, plant, mocap,
controller, radio, supervisor, viewer; graph.py lists them for a config; common.py is their
shared shell."""
