"""The progress bars share one column builder (duplicate D8)."""

from __future__ import annotations

import io

from rich.console import Console
from rich.progress import Progress, TextColumn

from rotorid import progress


def test_both_bars_render_from_one_column_builder(monkeypatch):
    """The step bar and the variants bar differ only by the variants' two counters, and a
    description with rich markup in it prints as it is (it may be a user's layout name)."""
    buf = io.StringIO()
    monkeypatch.setattr(progress, "console", Console(file=buf, force_terminal=True, width=120))
    monkeypatch.setattr(progress, "_enabled", lambda quiet: True)
    base = progress._columns()
    extra = progress._columns(TextColumn("x"), TextColumn("y"))
    assert len(extra) == len(base) + 2
    assert [type(c) for c in extra[:3]] == [type(c) for c in base[:3]]
    assert [type(c) for c in extra[-4:]] == [type(c) for c in base[-4:]]
    with progress.progress_bar("filter [[/b]x]", 10) as adv:
        adv(10)
    with progress.variants_bar(4) as update:
        update(3, 1, 1)
    out = buf.getvalue()
    assert "filter [[/b]x]" in out
    assert "1 running" in out and "1 failed" in out and "3/4" in out
    assert isinstance(Progress(*base).columns[0], TextColumn)
