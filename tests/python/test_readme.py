"""The README's Python quick start runs as written (documentation that cannot rot)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_quick_start_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    assert blocks, "the README has no Python quick start"
    exec(compile(blocks[0], str(README), "exec"), {})
    printed = capsys.readouterr().out.split()
    # analyze(): the Routh bound b(k + ke)/(m ke) = 300 for k = 0, and a stable loop
    assert float(printed[0]) == 300.0 and printed[2] == "True"
    # the curved-surface force error with noise and filter stays within a fraction of a newton
    assert float(printed[3]) < 0.3
