"""The run's token, the addresses a commanding server may listen on, the origins it lets in."""

import pytest

from eyerobot_common import access
from eyerobot_common.access import AccessError, OriginPolicy

GIVEN = 'a-given-token-0123456789'


def test_a_token_is_new_per_run_given_or_none():
    first, second = access.run_token({}), access.run_token({})
    assert first != second and len(first) == 2 * access.TOKEN_BYTES
    assert access.run_token({access.TOKEN_ENV: GIVEN}) == GIVEN
    assert access.run_token({access.TOKEN_ENV: ''}) is None


@pytest.mark.parametrize('given, words', [('short', 'at least 16'),
                                          ('a token with spaces in it', "' ' is not allowed"),
                                          ('token&admin=1-0123456789', "'&' is not allowed")])
def test_a_given_token_that_is_guessable_or_not_url_safe_is_refused(given, words):
    with pytest.raises(AccessError, match=words):
        access.run_token({access.TOKEN_ENV: given})


def test_tokens_match_only_when_equal():
    assert access.token_matches(GIVEN, GIVEN)
    for other in (None, '', GIVEN[:-1], GIVEN + 'x', GIVEN.upper(), 'é' * 24):
        assert not access.token_matches(other, GIVEN)


@pytest.mark.parametrize('host, loopback', [('127.0.0.1', True), ('127.0.1.7', True),
                                            ('::1', True), ('[::1]', True),
                                            ('localhost', True), ('LocalHost', True),
                                            ('0.0.0.0', False), ('', False), ('::', False),
                                            ('192.168.1.5', False), ('example.org', False)])
def test_loopback_addresses(host, loopback):
    assert access.is_loopback(host) is loopback


def test_beyond_loopback_only_with_a_token():
    access.check_binding('127.0.0.1', None, 'the panel')
    access.check_binding('0.0.0.0', GIVEN, 'the panel')
    with pytest.raises(AccessError, match='the panel on 0.0.0.0: an address other than '
                       'loopback needs a token'):
        access.check_binding('0.0.0.0', None, 'the panel')


@pytest.mark.parametrize('text, origin', [
    ('http://127.0.0.1:8080', ('http', '127.0.0.1', 8080)),
    ('HTTP://LocalHost:8080', ('http', 'localhost', 8080)),
    ('https://proxy.example', ('https', 'proxy.example', 443)),
    ('http://evil.example', ('http', 'evil.example', 80)),
    ('http://[::1]:8080', ('http', '::1', 8080)),
    ('null', None), ('', None), ('file://', None), ('chrome-extension://abc', None),
    ('http://127.0.0.1:99999', None), ('http://user@127.0.0.1:8080', None),
    ('http://127.0.0.1:8080/page', None)])
def test_origins_are_read_as_scheme_host_port(text, origin):
    assert access.parse_origin(text) == origin


def test_allowed_origins_are_checked():
    assert access.parse_allowed_origins('https://a.example:8443, http://b.example') == {
        ('https', 'a.example', 8443), ('http', 'b.example', 80)}
    assert access.parse_allowed_origins('') == frozenset()
    with pytest.raises(AccessError, match="'proxy.example' is no origin"):
        access.parse_allowed_origins('proxy.example')


def test_a_loopback_server_lets_in_its_own_origins_only():
    policy = OriginPolicy('127.0.0.1', 8080)
    for own in ('http://127.0.0.1:8080', 'http://localhost:8080', 'http://[::1]:8080'):
        assert policy.allows(own, '127.0.0.1:8080'), own
    for foreign in ('http://evil.example', 'http://evil.example:8080',
                    'http://127.0.0.1:8081', 'https://127.0.0.1:8080', 'null'):
        assert not policy.allows(foreign, '127.0.0.1:8080'), foreign
    # A DNS name rebound to 127.0.0.1: its page is of its own origin and asks for its own
    # Host; the Host is refused.
    assert not policy.host_allowed('evil.example:8080')
    assert policy.host_allowed('localhost:8080') and policy.host_allowed('[::1]:8080')


def test_allowed_origins_let_a_proxy_in():
    proxy = access.parse_allowed_origins('https://proxy.example:8443')
    policy = OriginPolicy('127.0.0.1', 8080, proxy)
    assert policy.allows('https://proxy.example:8443', 'proxy.example:8443')
    assert policy.host_allowed('proxy.example:8443')
    assert not policy.allows('https://proxy.example', 'proxy.example')
    assert 'allowed_origins https://proxy.example:8443' in policy.describe()


def test_a_server_on_every_address_lets_in_the_host_asked_for():
    policy = OriginPolicy('0.0.0.0', 8080)
    assert policy.allows('http://lab-pc.local:8080', 'lab-pc.local:8080')
    assert not policy.allows('http://evil.example:8080', 'lab-pc.local:8080')
    assert policy.host_allowed('anything:8080')
