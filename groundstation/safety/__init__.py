"""Safety: the supervisor's pure rules (rules.py)."""
