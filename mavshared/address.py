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


def in_use_hint(option: str, host: str, port: int) -> str:
    """The way out of "address already in use": what holds the port, and ``option HOST:0``.

    Said by both processes of the pair (``sim --bind``, ``fomav fc --bind``), so it
    lives here; the holder is looked up in ``/proc`` (Linux, own processes only).
    """
    holder = udp_port_holder(port)
    held = f"held by {holder}" if holder else "another process holds it (`ss -ulpn` shows which)"
    return f"{held}; stop it, or give {option} {format_hostport(host, 0)} for any free port"


def udp_port_holder(port: int) -> str | None:
    """``pid N (command line)`` of a process with a UDP socket on ``port``, or None."""
    import os

    inodes = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(table, encoding="ascii") as f:
                rows = f.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            if len(cols) > 9 and int(cols[1].rpartition(":")[2], 16) == port:
                inodes.add(f"socket:[{cols[9]}]")
    if not inodes:
        return None
    for pid in filter(str.isdigit, _listdir("/proc")):
        for fd in _listdir(f"/proc/{pid}/fd"):
            try:
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if link in inodes:
                return f"pid {pid} ({_cmdline(pid)})"
    return None


def _listdir(path: str) -> list[str]:
    import os

    try:
        return os.listdir(path)
    except OSError:
        return []


def _cmdline(pid: str) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            text = " ".join(f.read().replace(b"\0", b" ").decode(errors="replace").split())
    except OSError:
        return "?"
    return text if len(text) <= 80 else text[:77] + "..."
