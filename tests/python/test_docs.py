"""The notebook-style example of docs/python.md runs as written (so the page cannot fall behind
the module): its first python code block, executed in a temporary directory."""

import os
import re

import pytest

import vmdsm

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "python.md")


def test_the_notebook_example_runs(program, tmp_path, monkeypatch):
    pytest.importorskip("pandas", reason="the example's table is a DataFrame (python3-pandas)")
    matplotlib = pytest.importorskip("matplotlib", reason="the example plots (python3-matplotlib)")
    matplotlib.use("Agg")
    with open(DOC) as f:
        blocks = re.findall(r"```python\n(.*?)```", f.read(), re.S)
    assert blocks, "docs/python.md has no python code block"
    monkeypatch.chdir(tmp_path)
    vmdsm.set_program(program)
    try:
        scope = {}
        exec(compile(blocks[0], "docs/python.md", "exec"), scope)
    finally:
        vmdsm.set_program(None)
        import matplotlib.pyplot as plt
        plt.close("all")
    assert scope["frame"].mask.any() and len(scope["stats"]) == 20
    assert (tmp_path / "rm.vmdsm").exists()
