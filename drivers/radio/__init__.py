"""Radio side: the send_setpoint encoding (setpoint.py) and the radio links built on it."""
