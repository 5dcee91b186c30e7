"""Identification of the DW model's constants from flight logs (tools.identify_downwash).

- ``samples``: the vertical-acceleration residuals of logged flights in downwash (the flight
  logs resampled by tools.knode.dataset, the nominal model and the thrust map taken as known);
- ``fit``: the least-squares fit of C_D, S (optionally B d, z0 and a bias) to them, with
  confidence intervals from an effective sample count; pure, arrays in and a result out.
"""
