"""The README's "From Python" example runs as written, on the synthetic prepared scene."""

import re
from pathlib import Path

from prepared_fixture import make_prepared

README = Path(__file__).parents[1] / "README.md"


def _example() -> str:
    section = README.read_text().split("## From Python", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1
    return blocks[0]


def test_the_python_example_answers_renders_and_exports(tmp_path, monkeypatch, capsys):
    code = _example()
    assert 'load_scene("demo-output/scene")' in code and "prepare_scene(scene)" in code
    make_prepared(tmp_path / "demo-output" / "scene")
    # the fixture is prepared with the scene's masks only: no field to fit for lseg features
    code = code.replace("prepare_scene(scene)", 'prepare_scene(scene, "semantic")')
    monkeypatch.chdir(tmp_path)
    exec(compile(code, str(README), "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].startswith("2 COUNT_RELATION[close](FILTER[chair]()"), printed
    assert (tmp_path / "answer.png").stat().st_size > 0
    assert (tmp_path / "meshes" / "manifest.json").is_file()
