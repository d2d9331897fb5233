#!/usr/bin/env python
"""Run the README's Python example: the fenced block right after the marker comment.

Usage: python .ci/readme_example.py README.md
Run it from any directory (CI runs it from outside the checkout, against an installed wheel).
"""

import re
import sys
from pathlib import Path

MARKER = "<!-- README example:"


def example(readme: Path) -> str:
    """The code of the first ```python block after the marker."""
    text = readme.read_text(encoding="utf-8")
    start = text.index(MARKER)
    match = re.compile(r"```python\n(.*?)```", re.S).search(text, start)
    if match is None:
        raise SystemExit(f"{readme}: no ```python block after {MARKER!r}")
    return match.group(1)


if __name__ == "__main__":
    code = example(Path(sys.argv[1]))
    exec(compile(code, "README example", "exec"), {"__name__": "__main__"})
