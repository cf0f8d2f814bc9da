"""``prgflow report`` and its registry: every committed result file has an entry whose commands parse and run.

The whole quick mode (every entry's quick variant) takes longer than a test should on a 2-core
machine (docs/results/README.md gives the measured time); ``test_quick_mode_runs_a_subset`` runs
a representative subset of cheap entries through the same command.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil

import pytest

from prgflow.cli.main import build_parser, main
from prgflow.optional import EXTRAS
from prgflow.results import runner
from prgflow.results.catalogue_training import SHIPPED
from prgflow.results.coverage import files_under, missing, uncovered
from prgflow.results.entry import Command, Copy, Entry, Layout, PythonCall, prgflow, step_paths
from prgflow.results.manifest import load_manifest, make_record, save_record, status
from prgflow.results.registry import NOT_RESULTS, all_entries, get_entry, select
from prgflow.results.runner import RunConfig, run_entries

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNNABLE = all_entries()
FILL = Layout(out="OUTDIR", work="WORKDIR")


def commands_of(entry: Entry):
    for quick in (False, True):
        for step in entry.steps_of(quick):
            if isinstance(step, Command):
                yield quick, step


# ---- the registry against the repository -------------------------------------------------------------------------

def test_every_file_in_docs_results_has_an_entry():
    assert uncovered(REPO, all_entries()) == [], "add an entry in prgflow/results/catalogue_*.py for each of these"


def test_every_file_an_entry_names_is_in_the_repository():
    assert missing(REPO, all_entries()) == []


def test_a_new_result_file_is_uncovered_until_an_entry_names_it(tmp_path):
    (tmp_path / "docs" / "results" / "sub").mkdir(parents=True)
    (tmp_path / "docs" / "results" / "sub" / "new.json").write_text("{}")
    for path in NOT_RESULTS:
        (tmp_path / path).write_text("x")
    assert uncovered(str(tmp_path), all_entries()) == ["docs/results/sub/new.json"]
    named = Entry(name="new", kind="benchmark", summary="s", outputs=("docs/results/sub/new.json",),
                  steps=(prgflow("eval orb --n 2 --json {out}/docs/results/sub/new.json"),),
                  quick=(prgflow("eval orb --n 1 --json {out}/docs/results/sub/new.json"),))
    assert uncovered(str(tmp_path), [named]) == []


@pytest.mark.parametrize("entry", RUNNABLE, ids=lambda e: e.name)
def test_every_command_is_accepted_by_the_cli_parser(entry, capsys):
    for quick, step in commands_of(entry):
        argv = [FILL.fill(a) for a in step.argv]
        try:
            build_parser(argv[0]).parse_args(argv)
        except SystemExit:
            pytest.fail(f"{entry.name} ({'quick' if quick else 'full'}): prgflow {' '.join(argv)}: {capsys.readouterr().err}")


@pytest.mark.parametrize("entry", RUNNABLE, ids=lambda e: e.name)
def test_every_output_is_written_by_a_step_of_the_entry(entry):
    for quick in (False, True):
        named = [p for s in entry.steps_of(quick) for p in step_paths(s)]
        for out in entry.outputs_of(quick):
            assert any(out == p or out.startswith(p.rstrip("/") + "/") for p in named), (entry.name, quick, out)
    assert set(entry.outputs_of(True)) <= set(entry.outputs)


def test_weights_extras_and_sources_are_real():
    for entry in all_entries():
        for name in entry.weights:
            assert os.path.isfile(os.path.join(REPO, "prgflow", "pretrained", name, "model.safetensors")), (entry.name, name)
        assert set(entry.extras) <= set(EXTRAS), entry.name
        for path in re.findall(r"[\w./-]+\.(?:md|yaml|json|txt)", entry.source):
            assert os.path.exists(os.path.join(REPO, path)), (entry.name, path)


def test_training_entries_run_the_lines_each_config_header_names():
    for name in SHIPPED:
        header = open(os.path.join(REPO, "configs", f"{name}.yaml"), encoding="utf-8").read()
        train, publish = get_entry(f"model-{name}").commands()
        assert f"#   {train}\n" in header
        publish_line = re.search(r"then ship it with: (prgflow publish \S+ \S+)", header).group(1)
        assert publish.startswith(publish_line + " --package-root prgflow/pretrained --docs-root docs/models")
    shipped = sorted(os.listdir(os.path.join(REPO, "prgflow", "pretrained")))
    assert sorted(n for n in shipped if os.path.isdir(os.path.join(REPO, "prgflow", "pretrained", n))) == sorted(SHIPPED)


def test_commands_are_those_the_result_files_record():
    """Known truth: where a result file stores the command that made it, the entry runs that command."""
    def recorded(path: str) -> str:
        return json.load(open(os.path.join(REPO, path), encoding="utf-8"))["command"]

    robustness = get_entry("robustness").commands()[0]
    assert robustness.replace(" --fresh", "") == recorded("docs/results/robustness/robustness.json").replace(" --fresh", "")
    def without_workdir(command: str) -> list[str]:  # the scratch folder differs between runs
        words = command.split()
        return sorted(w for i, w in enumerate(words) if w != "--workdir" and (i == 0 or words[i - 1] != "--workdir"))

    for model in ("vanilla4-t2s2-large-gamma2", "vanilla4-t2s2-small-half-gamma2"):
        ours = get_entry(f"accuracy-{model}").commands()[0]
        theirs = recorded(f"docs/results/accuracy_runtimes_{model}.json")
        assert without_workdir(ours) == without_workdir(theirs)
    tables = get_entry("paper-tables").commands()[0]
    assert tables == recorded("docs/results/AccCombined.json")  # written by `experiments all`, the entry's step
    header = open(os.path.join(REPO, "docs/results/DiffWarping.md"), encoding="utf-8").read()
    assert f"Command: `{tables}`" in header


def test_select_by_name_or_file_and_unknown_patterns():
    assert [e.name for e in select(["speed-targets*"])] == ["speed-targets", "speed-targets-2"]
    assert [e.name for e in select(["docs/results/classical.md"])] == ["classical"]
    with pytest.raises(Exception, match="matches no entry"):
        select(["no-such-entry"])


def test_layout_fills_placeholders():
    step = prgflow("bench classical --json {out}/docs/results/c.json --out {work}/x")
    assert step.text(Layout(out="", work="W")) == "prgflow bench classical --json docs/results/c.json --out W/x"
    assert Layout(out="/tmp/o", work="w").fill("{out}/docs/results/c.json") == "/tmp/o/docs/results/c.json"
    assert step_paths(step) == ["docs/results/c.json"]
    assert step_paths(Copy("{work}/a.png", "docs/results/b.png")) == ["docs/results/b.png"]


# ---- staleness -------------------------------------------------------------------------------------------------

def fake_repo(tmp_path) -> str:
    root = tmp_path / "repo"
    (root / "docs" / "results").mkdir(parents=True)
    (root / "prgflow" / "pretrained" / "m").mkdir(parents=True)
    (root / "prgflow" / "pretrained" / "m" / "model.safetensors").write_bytes(b"weights v1")
    return str(root)


def writer(name: str, text: str) -> PythonCall:
    return PythonCall("prgflow.io_utils:write_text_atomic", (f"{{out}}/docs/results/{name}", text))


def cheap(name: str, text: str = "x", weights: tuple[str, ...] = ()) -> Entry:
    return Entry(name=name, kind="benchmark", summary=name, outputs=(f"docs/results/{name}.txt",),
                 steps=(writer(f"{name}.txt", text),), quick=(writer(f"{name}.txt", text + " quick"),), weights=weights)


def test_a_header_added_above_an_edited_output_keeps_it_fresh_but_a_changed_table_does_not(tmp_path):
    root = fake_repo(tmp_path)
    entry = dataclasses.replace(cheap("t", text="| table |\n| 1 |\n"), edited=("docs/results/t.txt",))
    out_file = os.path.join(root, "docs", "results", "t.txt")
    open(out_file, "w").write("| table |\n| 1 |\n")
    save_record(root, "t", make_record(entry, root, root, quick=False, seconds=1.0))
    record = load_manifest(root)["t"]
    open(out_file, "w").write("# A header\n\nby hand, above the table\n| table |\n| 1 |\n")
    assert status(entry, record, root, root).fresh
    open(out_file, "w").write("# A header\n| table |\n| 2 |\n")  # the generated text itself changed
    assert not status(entry, record, root, root).fresh
    plain = cheap("t", text="| table |\n| 1 |\n")  # not an edited output: any change is stale
    open(out_file, "w").write("# A header\n| table |\n| 1 |\n")
    assert not status(plain, record, root, root).fresh


def test_status_names_what_changed_since_the_record(tmp_path):
    root = fake_repo(tmp_path)
    entry = cheap("a", weights=("m",))
    out_file = os.path.join(root, "docs", "results", "a.txt")
    open(out_file, "w").write("x")
    assert status(entry, None, root, root).state == "unrecorded"
    save_record(root, "a", make_record(entry, root, root, quick=False, seconds=1.0))
    record = load_manifest(root)["a"]
    assert status(entry, record, root, root).fresh

    open(out_file, "a").write(" edited")
    assert [r for r in status(entry, record, root, root).reasons] == [
        "docs/results/a.txt changed since (edited by hand, or written by another command)"]
    open(out_file, "w").write("x")
    with open(os.path.join(root, "prgflow", "pretrained", "m", "model.safetensors"), "wb") as f:
        f.write(b"weights v2")
    assert status(entry, record, root, root).reasons == ("weights m changed since",)
    with open(os.path.join(root, "prgflow", "pretrained", "m", "model.safetensors"), "wb") as f:
        f.write(b"weights v1")
    changed = dataclasses.replace(entry, steps=(writer("a.txt", "other"),))
    assert status(changed, record, root, root).reasons == ("its command changed since it was regenerated",)
    os.remove(out_file)
    assert "docs/results/a.txt is missing" in status(entry, record, root, root).reasons


def test_check_on_a_copy_of_the_repository(tmp_path, capsys):
    root = tmp_path / "copy"
    shutil.copytree(os.path.join(REPO, "docs", "results"), root / "docs" / "results")
    for folder in (("docs", "models"), ("prgflow", "pretrained"), ("prgflow", "refinement")):
        (root / folder[0]).mkdir(exist_ok=True)
        os.symlink(os.path.join(REPO, *folder), root / os.path.join(*folder))
    assert main(["report", "--check", "--root", str(root)]) == 1  # the training entries are never run by default
    out = capsys.readouterr().out
    assert "0 file(s) no entry accounts for" in out and "unrecorded model-resnet4-t2s2-large:" in out

    swap = get_entry("swap-power")
    save_record(str(root), swap.name, make_record(swap, str(root), str(root), quick=False, seconds=1.0))
    assert main(["report", "--check", "--root", str(root), "--only", "swap-power"]) == 0
    with open(root / "docs" / "results" / "swap.power.png", "ab") as f:
        f.write(b"\0")
    assert main(["report", "--check", "--root", str(root), "--only", "swap-power"]) == 1
    assert "stale      swap-power: docs/results/swap.power.png changed since" in capsys.readouterr().out

    (root / "docs" / "results" / "stray.csv").write_text("a,b\n")
    main(["report", "--check", "--root", str(root), "--json", str(tmp_path / "check.json")])
    doc = json.load(open(tmp_path / "check.json"))
    assert doc["uncovered"] == ["docs/results/stray.csv"]
    assert doc["entries"]["swap-power"]["state"] == "stale"


# ---- running ---------------------------------------------------------------------------------------------------

def test_an_interrupted_run_continues_with_the_first_unfinished_entry(tmp_path, monkeypatch):
    root = fake_repo(tmp_path)
    first, second = cheap("one", "1"), cheap("two", "2")
    cfg = RunConfig(root=root, out=root, work=os.path.join(root, "prgflow-out", "report"))
    real = runner.run_entry

    def interrupted(entry, cfg):
        if entry.name == "two":
            raise KeyboardInterrupt
        return real(entry, cfg)

    monkeypatch.setattr(runner, "run_entry", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_entries([first, second], cfg, say=lambda line: None)
    assert list(load_manifest(root)) == ["one"]

    monkeypatch.setattr(runner, "run_entry", real)
    lines: list[str] = []
    outcomes = run_entries([first, second], cfg, say=lines.append)
    assert [(o.entry, o.state) for o in outcomes] == [("one", "skipped"), ("two", "done")]
    assert lines[0] == "[1/2] one: up to date, skipped"
    assert open(os.path.join(root, "docs", "results", "two.txt")).read() == "2"
    assert [o.state for o in run_entries([first, second], cfg, say=lambda line: None)] == ["skipped", "skipped"]
    assert [o.state for o in run_entries([first], dataclasses.replace(cfg, fresh=True), say=lambda line: None)] == ["done"]


def test_a_failed_entry_is_one_line_and_stops_the_run_unless_keep_going(tmp_path):
    root = fake_repo(tmp_path)
    broken = dataclasses.replace(cheap("bad"), steps=(prgflow("eval --n 0 identity"),))
    cfg = RunConfig(root=root, out=root, work=os.path.join(root, "prgflow-out", "report"))
    outcomes = run_entries([broken, cheap("after")], cfg, say=lambda line: None)
    assert [o.state for o in outcomes] == ["failed"]
    assert "exited with 2" in outcomes[0].message and "\n" not in outcomes[0].message
    outcomes = run_entries([broken, cheap("after")], dataclasses.replace(cfg, keep_going=True), say=lambda line: None)
    assert [o.state for o in outcomes] == ["failed", "done"]
    assert "bad" not in load_manifest(root)


def test_an_entry_measured_on_another_kind_of_host_is_skipped_with_its_reason(tmp_path, monkeypatch):
    root = fake_repo(tmp_path)
    cfg = RunConfig(root=root, out=root, work=os.path.join(root, "prgflow-out", "report"))
    here = dataclasses.replace(cheap("here", "1"), host=("avx2", "!avx512f"))
    there = dataclasses.replace(cheap("there", "2"), host=("avx512f", "!avx512_vnni"))
    monkeypatch.setattr(runner, "cpu_flags", lambda: {"avx2", "fma"})
    lines: list[str] = []
    outcomes = run_entries([there, here], cfg, say=lines.append)
    assert [(o.entry, o.state) for o in outcomes] == [("there", "skipped"), ("here", "done")]
    assert "with avx512f, without avx512_vnni; this one is not" in lines[0] and "\n" not in lines[0]
    assert not os.path.exists(os.path.join(root, "docs", "results", "there.txt"))
    quick = dataclasses.replace(cfg, quick=True, out=os.path.join(root, "prgflow-out", "quick"))
    assert [o.state for o in run_entries([there], quick, say=lambda line: None)] == ["done"]  # a quick run proves steps


def test_quick_mode_runs_a_subset(tmp_path, capsys):
    """A representative subset of cheap entries: an evaluation captured from stdout, a benchmark, a library plot."""
    out = tmp_path / "quick"
    only = ["--only", "per-image-orb,classical,swap-power"]
    assert main(["report", "--quick", "--out", str(out), *only]) == 0
    rows = json.load(open(out / "docs" / "results" / "per_image" / "orb.json"))
    assert [r["n"] for r in rows if r.get("image") is None] == [12, 12]  # the quick variant's --n, on both sets
    assert (out / "docs" / "results" / "per_image" / "orb.txt").read_text().startswith("E_* in paper px (medians)")
    assert (out / "docs" / "results" / "swap.power.png").read_bytes()[:4] == b"\x89PNG"
    records = load_manifest(str(out))
    assert sorted(records) == ["classical", "per-image-orb", "swap-power"] and all(r["quick"] for r in records.values())
    assert not any(str(tmp_path) in c for r in records.values() for c in r["command"])  # no machine path recorded
    capsys.readouterr()
    assert main(["report", "--quick", "--out", str(out), *only]) == 0
    assert capsys.readouterr().out.count("up to date, skipped") == 3


def test_refusals_are_one_line(tmp_path, capsys):
    assert main(["report", "--quick", "--out", REPO, "--only", "classical"]) == 2
    assert "--quick never writes over the committed results" in capsys.readouterr().err
    assert main(["report", "--list", "--only", "nope*"]) == 2
    err = capsys.readouterr().err
    assert "matches no entry" in err and err.count("\n") == 1
    assert main(["report", "--only", "model-resnet4-t2s2-large"]) == 2
    assert "add --training" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["report", "--quick", "--out", str(blocker / "sub"), "--only", "classical"]) == 2


def test_list_names_every_entry(tmp_path, capsys):
    assert main(["report", "--list", "--json", str(tmp_path / "list.json")]) == 0
    doc = json.load(open(tmp_path / "list.json"))
    assert [e["name"] for e in doc["entries"]] == [e.name for e in all_entries()]
    assert f"{len(all_entries())} entries" in capsys.readouterr().out
    assert len(files_under(REPO)) > 0


def test_the_detach_warps_tables_are_the_paper_tables_runs_but_for_the_option():
    paper = list(get_entry("paper-tables").steps[0].argv)
    steps = get_entry("detach-warps-architectures").steps
    assert [s.argv[1] for s in steps] == ["DiffArchLarge", "DiffArchSmall"]
    for step in steps:
        argv = list(step.argv)
        assert argv[-1] == "--detach-warps"
        mine, theirs = argv[2:-1], paper[2:]
        out = theirs.index("--out")
        assert mine[:out] + mine[out + 2:] == theirs[:out] + theirs[out + 2:]  # same budget, photographs, runs cache


def test_the_warp_gradient_runs_train_the_diff_arch_large_resnet4_row():
    from prgflow.experiments.runner import Budget, Runner
    from prgflow.experiments.spec import RunSpec
    from prgflow.training.config import load_config

    paper = list(get_entry("paper-tables").steps[0].argv)
    value = lambda flag: paper[paper.index(flag) + 1]  # noqa: E731
    budget = Budget(steps=int(value("--budget-steps")), batch_size=int(value("--batch-size")), lr=float(value("--lr")),
                    source=value("--source"), schedule=value("--schedule"))
    row = Runner(budget, runs_dir="unused", train=False).train_config(RunSpec("resnet", "large", "Tx2,Sx2"), "unused")
    mine = load_config(os.path.join(REPO, "configs", "experiments", "warp-gradient-resnet4-t2s2-large.yaml"))
    fields = ("arch", "size", "warps", "grey", "source", "gamma", "da_strength", "batch_size", "lr", "lr_schedule",
              "warmup_steps", "total_steps", "seed", "val_pairs", "detach_warps")
    assert {f: getattr(mine, f) for f in fields} == {f: getattr(row, f) for f in fields}
    assert mine.extra.get("input", "I") == row.extra["input"] == "I"
