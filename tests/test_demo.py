"""``clr3d demo``: the whole path on a small generated scene."""

import json

from clr3d_core.cli import main as cli


def test_demo_runs_the_whole_path_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "d"
    args = ["demo", "--out", str(out), "--views", "8", "--size", "48x36", "--iterations", "0",
            "--per-family", "1", "--format", "ply"]
    assert cli.main([*args, "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert len(r["questions"]) == 4  # one of each family
    assert {q["family"] for q in r["questions"]} == {"concept", "counting", "relation",
                                                       "comparison"}
    for q in r["questions"]:
        assert (out / "pictures" / q["picture"].split("/")[-1]).is_file()
        assert q["answer"]
    page = (out / "index.html").read_text()
    assert all(q["question"].replace("'", "&#x27;") in page for q in r["questions"])
    for mode in ("colour", "concept", "instance", "room"):
        assert (out / "pictures" / f"overview_{mode}.png").is_file()
    manifest = json.loads((out / "meshes" / "manifest.json").read_text())
    assert manifest["format"] == "ply" and manifest["parts"]
    assert (out / "contact_sheet.png").is_file()
    assert (out / "scene" / "preview" / "floorplan.png").is_file()
    assert cli.main(args) == 2
    assert "use --force" in capsys.readouterr().err
