"""``--bind``/``--sim``-style options as addresses: parsed, the host resolved.

Apart from :mod:`fomav.link.udp` (which loads the codec) so that a command can check
its addresses before anything starts without loading MAVLink.
"""

from __future__ import annotations

import socket

from fomav.errors import UserError
from mavshared.address import DEFAULT_HOST, Address, AddressError, parse_hostport


def parse_address(text: str, option: str, default_host: str = DEFAULT_HOST) -> Address:
    """``HOST:PORT`` (or ``:PORT`` / ``PORT``, :mod:`mavshared.address`) whose host resolves.

    A bad one is a :class:`UserError` naming ``option`` and the text.
    """
    try:
        host, port = parse_hostport(text, default_host)
    except AddressError as exc:
        raise UserError(f"{option} {text!r}: {exc}") from None
    try:
        socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except socket.gaierror:
        raise UserError(f"{option} {text!r}: unknown host {host!r}") from None
    return host, port
