"""Motion-capture sources: the libmotioncapture-shaped interface (base.py), the mock fed by
the plant process, the motioncapture adapter and a flight-log replay."""
