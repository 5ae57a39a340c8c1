"""The examples of docs/architecture.md run as written, on the tiny recording."""

import re
from pathlib import Path

DOC = Path(__file__).parents[1] / "docs" / "architecture.md"


def test_architecture_examples_run(tiny_recording, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 3
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), {"RECORDING": tiny_recording})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].endswith(" keyframes") and int(printed[0].split()[0]) > 10
    assert "sonar" in printed[1]
    assert printed[2].startswith("[array(")
