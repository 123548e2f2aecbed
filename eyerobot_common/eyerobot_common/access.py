"""Who may command a server that can move the robot (the web panel, the Foxglove bridge
with control on): the run's token, the addresses a server may listen on, and the web
origins it lets in. No ROS.

The token is `EYEROBOT_TOKEN` when that is set, else a new random one per run; it lives
only in the environment of the run's processes, and a given token is compared in
constant time. An origin is a web page's (scheme, host, port), from its `Origin` header.
The rules and the trust model: docs/security.md.
"""

import hmac
import ipaddress
import os
import secrets
import string
from collections.abc import Iterable, Mapping
from urllib.parse import urlsplit

TOKEN_ENV = 'EYEROBOT_TOKEN'
TOKEN_BYTES = 24          # a new token: 48 hex digits (Jupyter's are as long)
MIN_TOKEN_CHARACTERS = 16  # a given token shorter than this is guessable
TOKEN_CHARACTERS = frozenset(string.ascii_letters + string.digits + '-._~')  # URL-safe
LOOPBACK_NAMES = ('localhost',)
DEFAULT_PORTS = {'http': 80, 'https': 443, 'ws': 80, 'wss': 443}

Origin = tuple[str, str, int]  # (scheme, host, port), lower case, brackets off IPv6


class AccessError(ValueError):
    """A token, address or origin a server refuses to start with, with the reason."""


def new_token() -> str:
    return secrets.token_hex(TOKEN_BYTES)


def check_token(token: str) -> str:
    """A given token, checked: long enough and URL-safe (it goes into a URL as it is)."""
    if len(token) < MIN_TOKEN_CHARACTERS:
        raise AccessError(f'{TOKEN_ENV}: {len(token)} characters; a token needs at least '
                          f'{MIN_TOKEN_CHARACTERS} (unset it for a new random one)')
    bad = sorted(set(token) - TOKEN_CHARACTERS)
    if bad:
        raise AccessError(f'{TOKEN_ENV}: {bad[0]!r} is not allowed in a token (letters, '
                          'digits and - . _ ~ only)')
    return token


def run_token(environ: Mapping[str, str] = os.environ) -> str | None:
    """The run's token: EYEROBOT_TOKEN's, checked; None where it is set to nothing (no
    token); a new one where it is not set."""
    given = environ.get(TOKEN_ENV)
    if given is None:
        return new_token()
    return check_token(given) if given else None


def token_matches(given: str | None, token: str) -> bool:
    """Whether a client's token is the run's, in time that does not depend on where they
    differ."""
    if given is None:
        return False
    return hmac.compare_digest(given.encode('utf-8', 'replace'), token.encode('utf-8'))


def is_loopback(host: str) -> bool:
    """Whether an address (or host name) a server listens on is this machine's only."""
    host = host.strip('[]').lower()
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_wildcard(host: str) -> bool:
    """Whether an address means every interface ('' , 0.0.0.0, ::)."""
    host = host.strip('[]')
    if host == '':
        return True
    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def check_binding(host: str, token: str | None, server: str) -> None:
    """A server that can move the robot listens beyond loopback only with a token."""
    if token is None and not is_loopback(host):
        raise AccessError(f'{server} on {host or "every address"}: an address other than '
                          f'loopback needs a token ({TOKEN_ENV} is set to nothing); unset it '
                          'for a new one, or listen on 127.0.0.1')


def parse_origin(text: str) -> Origin | None:
    """An Origin header's (or an allowed origin's) (scheme, host, port); None for one that
    is none ('null', junk, a scheme other than http and https)."""
    try:
        parts = urlsplit(text.strip())
        port = parts.port
    except ValueError:
        return None
    scheme, host = parts.scheme.lower(), (parts.hostname or '').lower()
    if scheme not in ('http', 'https') or not host or parts.path not in ('', '/') or \
            parts.query or parts.fragment or parts.username is not None:
        return None
    return scheme, host, DEFAULT_PORTS[scheme] if port is None else port


def parse_allowed_origins(text: str, what: str = 'allowed_origins') -> frozenset[Origin]:
    """Space- or comma-separated origins, each checked (AccessError names a bad one)."""
    allowed = set()
    for item in text.replace(',', ' ').split():
        origin = parse_origin(item)
        if origin is None:
            raise AccessError(f'{what}: {item!r} is no origin; expected scheme://host[:port], '
                              'for example https://proxy.example:8443')
        allowed.add(origin)
    return frozenset(allowed)


def host_of(header: str) -> tuple[str, int | None]:
    """A Host header's host (lower case, brackets off) and port (None if it has none)."""
    try:
        parts = urlsplit(f'//{header.strip()}')
        return (parts.hostname or '').lower(), parts.port
    except ValueError:
        return '', None


class OriginPolicy:
    """The web origins a server on (host, port) lets in: its own, and `allowed`.

    Its own are the scheme's origins of the names the server is reached by: for one on
    loopback, 127.0.0.1, localhost and ::1 (a page on another name is another site, as
    is a rebound DNS name); for one on a named address, that address; for one on every
    address, the Host its browser asked for (a rebound name passes that check; the
    token is what keeps it out).
    """

    def __init__(self, host: str, port: int, allowed: Iterable[Origin] = (),
                 scheme: str = 'http'):
        self.host, self.port, self.scheme = host.strip('[]').lower(), port, scheme
        self.allowed = frozenset(allowed)

    def own_hosts(self, request_host: str) -> set[str]:
        if is_loopback(self.host):
            return {'127.0.0.1', 'localhost', '::1', self.host}
        if is_wildcard(self.host):
            return {request_host} if request_host else set()
        return {self.host}

    def host_allowed(self, host_header: str | None) -> bool:
        """A request's Host header names this server (a loopback server answers only to
        loopback names: a page whose DNS name was rebound to 127.0.0.1 sends its own)."""
        if not is_loopback(self.host):
            return True
        host, _ = host_of(host_header or '')
        return is_loopback(host) or any(host == h for _, h, _ in self.allowed)

    def allows(self, origin_header: str, host_header: str | None) -> bool:
        """Whether a request with this Origin header may in."""
        origin = parse_origin(origin_header)
        if origin is None:
            return False
        if origin in self.allowed:
            return True
        request_host, _ = host_of(host_header or '')
        scheme, host, port = origin
        return scheme == self.scheme and port == self.port and \
            host in self.own_hosts(request_host)

    def describe(self) -> str:
        """The origins let in, for a refusal."""
        own = 'the Host asked for' if is_wildcard(self.host) else ', '.join(
            f'{self.scheme}://{_bracketed(h)}:{self.port}' for h in sorted(
                self.own_hosts('')))
        extra = ' '.join(f'{s}://{_bracketed(h)}:{p}' for s, h, p in sorted(self.allowed))
        return own + (f'; allowed_origins {extra}' if extra else '')


def _bracketed(host: str) -> str:
    return f'[{host}]' if ':' in host else host


def url_host(host: str) -> str:
    """A listening address as a URL's host: a wildcard as this machine's loopback."""
    return '127.0.0.1' if is_wildcard(host) else _bracketed(host.strip('[]'))
