"""Domain ids are reserved through domain_coordinator, so launch_testing and this project agree."""

import contextlib
import subprocess
import sys
from typing import Iterator

from alqg_ros.ros.domain import FIRST_ID, LAST_ID, release_domain_id, reserve_domain_id


HOLDER = """
import sys
import domain_coordinator
wanted = int(sys.argv[1])
try:
    with domain_coordinator.domain_id((lambda: wanted) if wanted else None) as domain:
        print('held', domain, flush=True)
        sys.stdin.read()
except RuntimeError:
    print('refused', flush=True)
"""


@contextlib.contextmanager
def held_elsewhere(domain: int = 0) -> Iterator[str]:
    """Ask another process to take ``domain`` (0: any) with domain_coordinator; yield the reply."""
    holder = subprocess.Popen([sys.executable, '-c', HOLDER, str(domain)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        yield holder.stdout.readline().strip()
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)


def seed_starting_at(domain: int) -> int:
    """Return a seed whose search starts at ``domain``."""
    span = LAST_ID - FIRST_ID + 1
    return next(seed for seed in range(span) if FIRST_ID + seed * 7919 % span == domain)


def test_ids_stay_in_domain_coordinators_range_below_the_ephemeral_ports():
    held = [reserve_domain_id() for _ in range(5)]
    try:
        assert len(set(held)) == 5
        assert all(1 <= domain <= 100 for domain in held)
    finally:
        for domain in held:
            release_domain_id(domain)


def test_a_reserved_id_is_refused_to_another_domain_coordinator_user():
    domain = reserve_domain_id()
    try:
        with held_elsewhere(domain) as answer:
            assert answer == 'refused'
    finally:
        release_domain_id(domain)
    with held_elsewhere(domain) as answer:
        assert answer == f'held {domain}'


def test_an_id_another_process_holds_is_skipped():
    with held_elsewhere() as answer:
        taken = int(answer.split()[1])
        domain = reserve_domain_id(seed=seed_starting_at(taken))
        release_domain_id(domain)
    assert domain != taken and FIRST_ID <= domain <= LAST_ID


def test_releasing_an_id_not_held_changes_nothing():
    release_domain_id(LAST_ID + 1)
    domain = reserve_domain_id()
    release_domain_id(domain)
    release_domain_id(domain)


def test_the_next_id_of_a_process_is_not_the_one_it_has_just_released():
    # A released id's ports can still be busy: Jazzy's ros2cli cannot start a daemon on a
    # domain for about 60 s after one was stopped there (its port stays in TIME_WAIT).
    first = reserve_domain_id()
    release_domain_id(first)
    second = reserve_domain_id()
    release_domain_id(second)
    assert second != first and FIRST_ID <= second <= LAST_ID
