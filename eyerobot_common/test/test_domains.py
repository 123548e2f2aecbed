"""Claiming a ROS_DOMAIN_ID: a free one, and not one released a moment ago."""

import os

import pytest

from eyerobot_common import domains


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(domains, 'LOCK_DIR', tmp_path)
    monkeypatch.setattr(domains, 'DOMAIN_IDS', range(1, 5))
    return tmp_path


def test_the_first_free_id_from_the_start(lock_dir):
    first, first_lock = domains.claim_domain_id(start=2)
    second, second_lock = domains.claim_domain_id(start=2)
    assert (first, second) == (2, 3)
    first_lock.close()
    second_lock.close()


def test_the_ids_wrap_around_and_run_out(lock_dir):
    held = [domains.claim_domain_id(start=4) for _ in range(4)]
    assert [domain for domain, _ in held] == [4, 1, 2, 3]
    with pytest.raises(RuntimeError, match='every ROS_DOMAIN_ID in range'):
        domains.claim_domain_id(start=1)
    for _, lock in held:
        lock.close()


def test_an_id_released_within_the_cool_down_is_skipped_while_another_is_free(lock_dir):
    domain, lock = domains.claim_domain_id(start=1)
    domains.release_domain_id(lock)
    assert domain == 1
    again, lock = domains.claim_domain_id(start=1, cool_down_s=60.0)
    assert again == 2
    domains.release_domain_id(lock)
    # Without a cool-down it is free again at once.
    first, lock = domains.claim_domain_id(start=1)
    assert first == 1
    lock.close()


def test_when_every_free_id_cools_down_the_one_released_longest_ago_is_taken(lock_dir):
    ages_s = {1: 10.0, 2: 30.0, 3: 20.0, 4: 5.0}
    for domain, age_s in ages_s.items():
        domain_id, lock = domains.claim_domain_id(start=domain)
        assert domain_id == domain
        domains.release_domain_id(lock)
        path = lock_dir / f'{domain}.lock'
        mtime = path.stat().st_mtime - age_s
        os.utime(path, (mtime, mtime))
    domain, lock = domains.claim_domain_id(start=1, cool_down_s=60.0)
    assert domain == 2
    lock.close()


def test_a_failed_try_does_not_restart_the_cool_down(lock_dir):
    """Trying a held ID must not look like a release (the file is opened, not rewritten)."""
    held, held_lock = domains.claim_domain_id(start=1)
    path = lock_dir / f'{held}.lock'
    os.utime(path, (1.0, 1.0))
    other, other_lock = domains.claim_domain_id(start=1)
    assert other == 2
    assert path.stat().st_mtime == 1.0
    held_lock.close()
    other_lock.close()
