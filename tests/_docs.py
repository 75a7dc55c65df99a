"""Comparing what a docs page's worked example prints with what the page says it prints."""

from __future__ import annotations

import re


def tokens(line: str) -> list[str]:
    """Numbers and words of a printed line, in order."""
    return re.findall(r"[-+]?\d[\d.e+-]*|[A-Za-z_]+", line)


def same_token(a: str, b: str, rel: float, floor: float = 0.0) -> bool:
    """Words equal; integers equal; floats within ``rel`` (relative) of the page's value.
    Two floats both below ``floor`` in size count as equal (round-off residuals)."""
    try:
        x, y = float(a), float(b)
    except ValueError:
        return a == b
    if abs(x) < floor and abs(y) < floor:
        return True
    return x == y if x.is_integer() and y.is_integer() else abs(x - y) <= rel * abs(y)


def same_line(got: str, want: str, rel: float, floor: float = 0.0) -> bool:
    """``got`` has the tokens of ``want``, each the same by :func:`same_token`."""
    g, w = tokens(got), tokens(want)
    return len(g) == len(w) and all(same_token(a, b, rel, floor)
                                    for a, b in zip(g, w, strict=True))


def run_worked_example(doc, heading: str) -> tuple[list[str], list[str]]:
    """Run the first ``python`` block after ``heading`` in the page ``doc`` (a Path) and
    return what it printed and what the following ``text`` block says it prints, as lines."""
    import contextlib
    import io

    section = doc.read_text().split(heading, 1)[1]
    code, printed = re.search(r"```python\n(.*?)```.*?```text\n(.*?)```", section,
                              flags=re.S).groups()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(doc), "exec"), {})
    return out.getvalue().splitlines(), printed.splitlines()
