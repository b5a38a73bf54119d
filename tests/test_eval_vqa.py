"""``clr3d eval``: the Table 1 layout on a tiny generated dataset."""

import json
import shutil

import pytest

from clr3d_core.cli import main as cli
from clr3d_core.errors import InputError
from clr3d_core.eval.vqa import COLUMNS, EvalConfig, evaluate_dataset, format_table


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("evalds") / "ds"
    assert cli.main(["dataset", str(out), "--scenes", "4", "--level", "single-room", "--seed",
                     "31", "--views", "6", "--size", "40x30"]) == 0
    return out


def test_oracle_instances_answer_everything_and_baselines_do_not(dataset):
    rows = ("Q-type (rand.)", "Q-type (freq.)", "CLR3D w/ instance")
    r = evaluate_dataset(dataset, EvalConfig(rows=rows))
    assert set(r["rows"]) == set(rows)
    assert all(set(cols) == set(COLUMNS) for cols in r["rows"].values())
    # the generator and the executor agree, and the grammar parser reads every template
    assert r["rows"]["CLR3D w/ instance"]["overall"] == 100.0
    # bias control: the answer cannot be guessed from the question type
    assert r["rows"]["Q-type (freq.)"]["overall"] < 60.0
    assert r["n_questions"] == sum(r["questions_per_family"].values()) > 0
    text = format_table(r)
    assert "CLR3D w/ instance" in text and "overall" in text
    answers = r["answers"]
    assert len(answers) == r["n_questions"]
    assert all(a["answers"]["CLR3D w/ instance"] == a["truth"] for a in answers)
    freq = sum(a["answers"]["Q-type (freq.)"] == a["truth"] for a in answers)
    assert abs(100.0 * freq / len(answers) - r["rows"]["Q-type (freq.)"]["overall"]) < 0.01
    assert {a["family"] for a in answers} <= set(COLUMNS[:-1])


def test_scene_rows_prepare_each_scene_and_score_it(dataset):
    r = evaluate_dataset(dataset, EvalConfig(rows=("CLR3D w/ semantic",), iterations=0))
    acc = r["rows"]["CLR3D w/ semantic"]["overall"]
    assert 0.0 <= acc <= 100.0
    assert set(r["per_scene"]) and all("CLR3D w/ semantic" in v for v in r["per_scene"].values())
    for sid in r["per_scene"]:
        assert (dataset / "scenes" / sid / ".clr3d" / "prepared" / "semantic").is_dir()


def test_eval_command_json_and_refusals(dataset, tmp_path, capsys):
    out = tmp_path / "table.json"
    rc = cli.main(["eval", str(dataset), "--rows", "Q-type (freq.),CLR3D w/ instance",
                   "--out", str(out), "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == 0 and json.loads(out.read_text())["rows"] == r["rows"]
    assert set(r["rows"]["Q-type (freq.)"]) == set(COLUMNS)
    assert "answers" not in r  # they go to --answers, not into the table
    rc = cli.main(["eval", str(dataset), "--rows", "Q-type (freq.)", "--out", str(out)])
    assert rc == 2 and "already exists" in capsys.readouterr().err
    answers = tmp_path / "answers.json"
    rc = cli.main(["eval", str(dataset), "--rows", "Q-type (rand.)", "--answers", str(answers),
                   "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == 0 and r["answers_file"] == str(answers)
    written = json.loads(answers.read_text())
    assert len(written) == r["n_questions"]
    assert set(written[0]) == {"scene_id", "question", "family", "template", "truth", "answers"}
    assert set(written[0]["answers"]) == {"Q-type (rand.)"}
    rc = cli.main(["eval", str(dataset), "--rows", "Q-type (rand.)", "--answers", str(answers)])
    assert rc == 2 and "--answers" in capsys.readouterr().err
    rc = cli.main(["eval", str(dataset), "--rows", "nonsense"])
    assert rc == 2 and "unknown Table 1 rows" in capsys.readouterr().err
    rc = cli.main(["eval", str(tmp_path)])
    assert rc == 2 and "splits.json" in capsys.readouterr().err


def test_a_split_without_questions_is_refused(dataset):
    with pytest.raises(InputError, match="no split"):
        evaluate_dataset(dataset, EvalConfig(split="nosuchsplit", rows=("Q-type (freq.)",)))


def test_several_datasets_pool_into_one_table(dataset, tmp_path, capsys):
    from clr3d_core.eval.vqa import evaluate_datasets

    other = tmp_path / "other"
    assert cli.main(["dataset", str(other), "--scenes", "3", "--level", "single-room", "--seed",
                     "47", "--views", "6", "--size", "40x30"]) == 0
    capsys.readouterr()
    cfg = EvalConfig(rows=("Q-type (freq.)", "CLR3D w/ instance"))
    one, two = evaluate_dataset(dataset, cfg), evaluate_dataset(other, cfg)
    both = evaluate_datasets([dataset, other], cfg)
    assert both["n_questions"] == one["n_questions"] + two["n_questions"]
    assert both["n_scenes"] == one["n_scenes"] + two["n_scenes"]
    assert both["datasets"] == [str(dataset), str(other)]
    # each dataset's baseline answers are its own; the table is over every question at once
    answers = both["answers"]
    assert [a["answers"] for a in answers] == [a["answers"] for a in one["answers"]
                                               + two["answers"]]
    right = sum(a["answers"]["Q-type (freq.)"] == a["truth"] for a in answers)
    assert abs(100.0 * right / len(answers) - both["rows"]["Q-type (freq.)"]["overall"]) < 0.01
    assert both["rows"]["CLR3D w/ instance"]["overall"] == 100.0
    assert {a["dataset"] for a in answers} == {str(dataset), str(other)}
    assert set(both["per_scene"]) == ({f"{dataset}/{s}" for s in one["per_scene"]}
                                      | {f"{other}/{s}" for s in two["per_scene"]})
    assert "of 2 datasets" in format_table(both) and "datasets" not in format_table(one)
    namesake = tmp_path / "x" / dataset.name  # another folder of the same name
    shutil.copytree(other, namesake)
    apart = evaluate_datasets([dataset, namesake], cfg)["per_scene"]
    assert len(apart) == len(one["per_scene"]) + len(two["per_scene"])
    # one dataset: exactly the single-dataset result
    assert evaluate_datasets([dataset], cfg) == one
    rc = cli.main(["eval", str(dataset), str(other), "--rows", "Q-type (freq.)", "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == 0 and r["n_questions"] == both["n_questions"]
    assert r["rows"]["Q-type (freq.)"] == both["rows"]["Q-type (freq.)"]
    rc = cli.main(["eval", str(dataset), str(other), "--bias"])
    assert rc == 2 and "one dataset" in capsys.readouterr().err
    rc = cli.main(["eval", str(dataset), str(tmp_path / "missing"), "--rows", "Q-type (freq.)"])
    assert rc == 2 and "splits.json" in capsys.readouterr().err
