"""The oracles in tests/fixtures are what they were when they were copied or generated:
every file is listed in tests/fixtures/SHA256SUMS (written by `sha256sum`; regenerate it with
the command in its test when a fixture is deliberately replaced) with its hash, nothing
unlisted sits beside them, and the copies of the workplace's shared fixtures (torch/, scipy/)
are the same bytes as their source when that directory is reachable."""

import hashlib
import os

from test_runs import REPO

FIXTURES = REPO / "tests" / "fixtures"
# regenerate: cd tests/fixtures && find . -type f ! -name SHA256SUMS | sed 's|^\./||' \
#   | LC_ALL=C sort | xargs sha256sum > SHA256SUMS


def listed():
    out = {}
    for line in (FIXTURES / "SHA256SUMS").read_text().splitlines():
        digest, name = line.split(maxsplit=1)
        out[name] = digest
    return out


def test_every_fixture_has_its_recorded_hash():
    sums = listed()
    present = sorted(str(p.relative_to(FIXTURES)) for p in FIXTURES.rglob("*")
                     if p.is_file() and p.name != "SHA256SUMS")
    assert present == sorted(sums), "files added or removed: " + str(set(present) ^ set(sums))
    changed = [n for n, d in sums.items() if hashlib.sha256((FIXTURES / n).read_bytes()).hexdigest() != d]
    assert changed == [], f"changed since SHA256SUMS was written: {changed}"


def test_the_shared_copies_match_their_source():
    shared = REPO.parent / "shared" / "fixtures"
    if not shared.is_dir():
        # outside this workplace the recorded hashes above are the check
        return
    names = [n for n in listed() if n.split("/")[0] in ("torch", "scipy")]
    assert len(names) == 10
    for n in names:
        assert (shared / n).read_bytes() == (FIXTURES / n).read_bytes(), f"{n} drifted from {shared / n}"
