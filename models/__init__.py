"""Vehicle, downwash and learned-residual models: each in a numpy form and a casadi form."""
