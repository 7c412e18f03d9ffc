"""``HOST:PORT`` on the command line, read one way by every process (sim and fomav alike).

``HOST:PORT``, ``[IPv6]:PORT``, ``:PORT`` and ``PORT`` are accepted; an empty
host is the default (``127.0.0.1``: the pair binds to loopback unless told
otherwise), the port an integer 0..65535 (0: any free port, where binding).
No name lookup here: each caller checks what it needs (the flight controller
resolves the host at once, the simulator when it binds) and words the error
with its option's name.
"""

from __future__ import annotations

Address = tuple[str, int]
DEFAULT_HOST = "127.0.0.1"
EXPECTED = "expected HOST:PORT with an integer port 0..65535"


class AddressError(ValueError):
    """Not ``HOST:PORT`` (the text is :data:`EXPECTED`)."""


def parse_hostport(text: str, default_host: str = DEFAULT_HOST) -> Address:
    """``"127.0.0.1:4560"`` -> ``("127.0.0.1", 4560)``; :class:`AddressError` if malformed."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = "", text
    if not (port_text.isascii() and port_text.isdigit()) or int(port_text) > 65535:
        raise AddressError(EXPECTED)
    return host.strip("[]") or default_host, int(port_text)


def format_hostport(host: str, port: int) -> str:
    """The text :func:`parse_hostport` reads back (IPv6 hosts in brackets)."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
