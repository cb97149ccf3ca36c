"""The README's transforms example runs as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_transforms_example_runs():
    text = README.read_text()
    section = text[text.index("## Transforms"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md (transforms example)", "exec"), {})
