"""The message bus: topics (topics.py), the ZeroMQ forwarder and sockets (zmq_bus.py), CURVE
keys (curve.py)."""
