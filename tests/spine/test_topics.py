"""The key-expression table: canonical, non-overlapping, the only place keys are written."""

from __future__ import annotations

import re
from pathlib import Path

from schemas.topics import ROOT, TOPICS, markdown_table, topic_for_key

REPO = Path(__file__).resolve().parents[2]


def test_keys_are_canonical_and_unique():
    keys = [t.key("v1", service="svc") if "{service}" in t.suffix else t.key("v1") for t in TOPICS]
    assert len(set(keys)) == len(keys)
    for key in keys:
        assert re.fullmatch(r"[a-z0-9_/-]+", key), key
        assert key.startswith(f"{ROOT}/v1/") and "//" not in key and not key.endswith("/")


def test_no_topic_prefix_of_another():
    suffixes = [t.suffix for t in TOPICS]
    for a in suffixes:
        for b in suffixes:
            if a != b:
                assert not b.startswith(a + "/"), (a, b)


def test_topic_for_key_round_trip():
    for t in TOPICS:
        key = t.key("v1", service="driver") if "{service}" in t.suffix else t.key("v1")
        assert topic_for_key(key) is t
    assert topic_for_key("other/v1/imu") is None


def test_no_key_literals_outside_the_table():
    pattern = re.compile(
        r"""["'](blimp/|pilot/command|motors/command|controller/status|sim/truth|health/)"""
    )
    offenders = []
    for path in list((REPO / "services").rglob("*.py")) + list((REPO / "dashboards").rglob("*.py")):
        if pattern.search(path.read_text()):
            offenders.append(str(path.relative_to(REPO)))
    assert offenders == []


def test_readme_documents_the_table():
    assert markdown_table() in (REPO / "README.md").read_text()
