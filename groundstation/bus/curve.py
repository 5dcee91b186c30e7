"""CurveZMQ for a bus that leaves the machine: keys from ``zmq.auth`` files, the authenticator.

The bus process binds both proxy sockets as CURVE servers (server key pair) and runs a ZAP
authenticator that admits only the client public key of the config. Every other process is a
CURVE client (client key pair) that also pins the server's public key, so it talks only to the
real bus. A peer without the client secret key can neither publish (states, commands,
verdicts, ...) nor subscribe; the handshake fails and ZeroMQ drops the connection.

Key files are the ``zmq.auth.create_certificates`` format: ``<name>.key`` holds a public key,
``<name>.key_secret`` both keys.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from groundstation.config import CurveKeys

log = logging.getLogger(__name__)


class CurveError(ValueError):
    """A key file is missing or holds no key of the kind needed."""


@dataclass(frozen=True)
class CurveCredentials:
    """z85-encoded keys; the server secret is None on machines that only run clients."""

    server_public: bytes
    client_public: bytes
    client_secret: bytes
    server_secret: bytes | None = None


def _key(path: Path, secret: bool) -> bytes:
    try:
        public, secret_key = zmq.auth.load_certificate(path)
    except (OSError, ValueError) as exc:
        raise CurveError(f"{path}: {exc}") from None
    key = secret_key if secret else public
    if not key:
        raise CurveError(f"{path}: holds no {'secret' if secret else 'public'} key")
    return key


def load_credentials(keys: CurveKeys, server: bool = False) -> CurveCredentials:
    """The keys of the config's files; ``server`` also loads the server secret key."""
    return CurveCredentials(
        server_public=_key(keys.server_public_key_file, secret=False),
        client_public=_key(keys.client_public_key_file, secret=False),
        client_secret=_key(keys.client_secret_key_file, secret=True),
        server_secret=_key(keys.server_secret_key_file, secret=True) if server else None,
    )


def secure_server(socket: zmq.Socket, creds: CurveCredentials) -> None:
    """Make ``socket`` (before bind) a CURVE server with the server key pair."""
    if creds.server_secret is None:
        raise CurveError("the server secret key was not loaded (load_credentials(server=True))")
    socket.curve_secretkey = creds.server_secret
    socket.curve_publickey = creds.server_public
    socket.curve_server = True


def secure_client(socket: zmq.Socket, creds: CurveCredentials) -> None:
    """Make ``socket`` (before connect) a CURVE client that accepts only the real server."""
    socket.curve_secretkey = creds.client_secret
    socket.curve_publickey = creds.client_public
    socket.curve_serverkey = creds.server_public


class _AllowedKeys:
    """ZAP credentials provider: admits the listed client public keys (z85)."""

    def __init__(self, keys: set[bytes]) -> None:
        self.keys = keys
        self.denied = 0

    def callback(self, domain: str, key: bytes) -> bool:
        if key in self.keys:
            return True
        self.denied += 1
        log.warning("bus: refused a CURVE client with an unknown key")
        return False


def start_authenticator(context: zmq.Context, creds: CurveCredentials) -> ThreadAuthenticator:
    """A running ZAP authenticator on ``context`` admitting only the client key."""
    auth = ThreadAuthenticator(context)
    auth.start()
    auth.configure_curve_callback("*", credentials_provider=_AllowedKeys({creds.client_public}))
    return auth
