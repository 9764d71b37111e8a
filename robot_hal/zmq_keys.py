"""Who may talk to a robot server: loopback by default, ZeroMQ CURVE with key files otherwise.

    make_keys("keys/")           # keys/server.key, server.key_secret, client.key, client.key_secret,
                                 # and keys/authorized/client.key (the public keys the server accepts)
    is_loopback("tcp://127.0.0.1:5555") -> True

A server bound to anything but loopback (or ipc://, inproc://) must be given a key folder: its own
secret key `server.key_secret` and a folder `authorized/` of client public keys; a client then needs
the server's public key and its own secret key (robot config: transport.server_key, client_key).
Connections without an authorized key are refused by the ZeroMQ authenticator (the client sees no
answer and times out). Key files are zmq.auth certificates (Z85 text).
"""
from __future__ import annotations

import ipaddress
import shutil
from pathlib import Path


class SecurityError(ValueError):
    """A bind or connect address that needs CURVE keys, or key files that are missing or unreadable."""


def host_of(address: str) -> str | None:
    """The host of a tcp://HOST:PORT address (None for ipc:// and inproc://)."""
    scheme, sep, rest = address.partition("://")
    if not sep or scheme not in ("tcp", "ipc", "inproc"):
        raise SecurityError(f"address {address!r}: expected tcp://HOST:PORT, ipc://PATH or inproc://NAME")
    if scheme != "tcp":
        return None
    host, sep, port = rest.rpartition(":")
    if not sep or not host:
        raise SecurityError(f"address {address!r}: expected tcp://HOST:PORT")
    return host.strip("[]")


def is_loopback(address: str) -> bool:
    """True for tcp:// on 127.0.0.0/8, ::1 or localhost, and for ipc:// / inproc:// (same machine)."""
    host = host_of(address)
    if host is None or host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name or '*': not provably loopback
        return False


KEY_FILES = ("server.key", "server.key_secret", "client.key", "client.key_secret", "authorized/client.key")


def make_keys(folder: str | Path, overwrite: bool = False) -> Path:
    """Write a server and a client key pair into `folder`, and authorize the client; returns folder.
    Existing key files are refused (FileExistsError) unless `overwrite`: replacing a deployed robot's
    keys locks its clients out."""
    import zmq.auth

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder}: is a file; allowed: a folder for the key files (created when missing)")
    existing = [n for n in KEY_FILES if (folder / n).exists()]
    if existing and not overwrite:
        raise FileExistsError(f"{folder} already holds keys ({', '.join(existing)}); replacing them locks out the clients "
                              f"that use them: pass --overwrite to make new ones, or choose another folder")
    folder.mkdir(parents=True, exist_ok=True)
    zmq.auth.create_certificates(str(folder), "server")
    zmq.auth.create_certificates(str(folder), "client")
    (folder / "authorized").mkdir(exist_ok=True)
    shutil.copy(folder / "client.key", folder / "authorized" / "client.key")
    for secret in folder.glob("*.key_secret"):
        secret.chmod(0o600)
    return folder


def load_keypair(path: str | Path, what: str) -> tuple[bytes, bytes | None]:
    """(public, secret) from a zmq.auth certificate file (secret is None for a public-only file)."""
    import zmq.auth

    path = Path(path)
    if not path.is_file():
        raise SecurityError(f"{what} {path} does not exist (make keys with `msarnn make-keys DIR`)")
    try:
        public, secret = zmq.auth.load_certificate(str(path))
    except Exception as e:  # zmq raises ValueError/OSError on bad files
        raise SecurityError(f"{what} {path} is not a ZeroMQ certificate: {e}") from None
    return public, secret
