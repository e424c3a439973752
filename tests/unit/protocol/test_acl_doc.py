"""docs/security.md's ACL table is what protocol.shell.acl_doc renders from the code."""

from __future__ import annotations

from pathlib import Path

import pytest

from protocol.shell.acl_doc import DOC, END, START, acl_table, with_table


def test_the_security_page_holds_the_current_acl_table() -> None:
    text = DOC.read_text()
    assert with_table(text) == text, "run `python -m protocol.shell.acl_doc`"


def test_the_table_follows_the_rules(monkeypatch: pytest.MonkeyPatch) -> None:
    from protocol.shell import session

    assert "`ugv/mavlink/command`" in acl_table()
    monkeypatch.setitem(session.PUBLISHERS, "recorder", ("ugv/mavlink/command",))
    row = next(line for line in acl_table().splitlines() if line.startswith("| `recorder`"))
    assert "`ugv/mavlink/command`" in row


def test_a_page_without_the_markers_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="markers"):
        with_table("no table here")
    page = f"intro\n{START}\nstale\n{END}\noutro\n"
    assert with_table(page) == f"intro\n{START}\n{acl_table()}\n{END}\noutro\n"
