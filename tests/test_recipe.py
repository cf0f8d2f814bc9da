"""Training recipes: a config's stages chain into one re-training command."""

import glob
import json
import os

import pytest
import yaml

from prgflow.errors import ConfigError
from prgflow.estimator import Estimator
from prgflow.training import load_config, train
from prgflow.training.checkpoint import read_last
from prgflow.training.lineage import chained_log, read_log, warm_start_steps
from prgflow.training.recipe import load_recipe, recipe_from_dict, run_recipe, stage_dir

from test_training import TINY

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_stages_inherit_the_base_and_start_from_the_previous_best():
    d = {**TINY, "lr": 5e-4, "max_steps": 100, "stop_at_step": 90, "out_dir": "runs/x",
         "stages": [{"lr": 3e-4, "max_steps": 70}, {"seed": 9, "gamma": "gamma2"}]}
    cfgs = recipe_from_dict(d, overrides={"batch_size": 8, "lr": 1e-3})
    assert [c.out_dir for c in cfgs] == ["runs/x", os.path.join("runs/x", "stage-2"), os.path.join("runs/x", "stage-3")]
    assert cfgs[0].init_from == ""
    assert cfgs[1].init_from == os.path.join("runs/x", "best.safetensors")
    assert cfgs[2].init_from == os.path.join("runs/x", "stage-2", "best.safetensors")
    # an override replaces what a stage inherits, not a stage's own entry
    assert [c.lr for c in cfgs] == [1e-3, 3e-4, 1e-3]
    assert [c.batch_size for c in cfgs] == [8, 8, 8]
    assert [c.max_steps for c in cfgs] == [100, 70, 100]
    assert [c.seed for c in cfgs] == [3, 3, 9]
    assert cfgs[2].gamma == "gamma2" and cfgs[1].gamma == "gamma1"
    # where a time budget stopped the base run is the base run's own
    assert [c.end_step for c in cfgs] == [90, 70, 100]


@pytest.mark.parametrize("bad, message", [
    ({"stages": {"lr": 1}}, "list of option mappings"),
    ({"stages": [{"init_from": "a.safetensors"}]}, "stage 2 sets"),
    ({"stages": [{"lrr": 1}]}, "stage 2: unknown training option"),
    ({"stop_at_step": -1}, "stop_at_step"),
])
def test_bad_recipes_say_what_is_wrong(bad, message):
    with pytest.raises(ConfigError, match=message):
        recipe_from_dict({**TINY, **bad})


def test_load_config_refuses_a_recipe(tmp_path):
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump({**TINY, "stages": [{"lr": 1e-4}]}))
    with pytest.raises(ConfigError, match="multi-stage recipe"):
        load_config(str(path))
    assert len(load_recipe(str(path))) == 2


def test_run_recipe_stops_at_an_unfinished_stage_and_resume_skips_finished_ones(tmp_path):
    cfgs = recipe_from_dict({**TINY, "max_steps": 10, "out_dir": str(tmp_path / "r"),
                             "stages": [{"max_steps": 20}, {"max_steps": 30}]})
    calls, runs_of = [], {}

    def fake_train(cfg, resume, progress, overwrite=False):
        calls.append((cfg.out_dir, resume))
        runs_of[cfg.out_dir] = runs_of.get(cfg.out_dir, 0) + 1
        finished = cfg.max_steps != 20 or runs_of[cfg.out_dir] > 1  # stage 2's first try hits its budget
        os.makedirs(cfg.out_dir, exist_ok=True)
        step = cfg.end_step if finished else 7
        with open(os.path.join(cfg.out_dir, "last.json"), "w") as f:
            json.dump({"step": step}, f)
        return {"step": step, "finished": finished}

    states = run_recipe(cfgs, fake_train)
    assert [c[0] for c in calls] == [cfgs[0].out_dir, cfgs[1].out_dir]  # stage 2 ran out of time: stage 3 waits
    assert not states[-1]["finished"]
    calls.clear()
    states = run_recipe(cfgs, fake_train, resume=True)
    assert calls == [(cfgs[1].out_dir, True), (cfgs[2].out_dir, True)]  # stage 1 was done: skipped
    assert states[0]["skipped"] and states[2]["finished"]


def test_a_two_stage_recipe_trains_and_counts_its_steps(tmp_path):
    """Really trained: stage 2 warm-starts from stage 1's best weights, stop_at_step ends a run early
    while its schedule spans max_steps, and publish's step count adds the stages up."""
    cfgs = recipe_from_dict({**TINY, "max_steps": 10, "lr_schedule": "cosine", "out_dir": str(tmp_path / "r"),
                             "stages": [{"max_steps": 20, "stop_at_step": 15, "lr": 5e-4}]})
    states = run_recipe(cfgs, train, progress=False)
    assert [s["step"] for s in states] == [10, 15] and all(s["finished"] for s in states)
    assert read_last(stage_dir(cfgs[0].out_dir, 2))["step"] == 15
    with open(os.path.join(cfgs[1].out_dir, "train_log.csv")) as f:
        rows = [r.split(",") for r in f.read().splitlines()[1:] if r.split(",")[3]]
    # cosine over 20 steps, stopped at 15: the last logged rate is well above the schedule's floor
    assert rows[-1][0] == "15" and float(rows[-1][3]) > 0.1 * 5e-4
    assert warm_start_steps(os.path.join(cfgs[1].out_dir, "best.safetensors")) == 15 + 10
    Estimator.from_pretrained(cfgs[1].out_dir)  # the last stage is a run folder publish can ship
    # the lineage's log: both stages on one axis, stage 2 shifted by stage 1's 10 steps
    log = chained_log(cfgs[1].out_dir)
    assert [int(r["stage"]) for r in log if r["loss"]] == [1, 1, 2, 2, 2]
    assert [r["step"] for r in log if r["loss"]] == [5, 10, 15, 20, 25]
    # a continuation of a shipped model puts that model's published log first
    before = [{"step": 3, "stage": 1, "loss": "0.1"}, {"step": 4, "stage": 2, "loss": "0.09"}]
    log = chained_log(cfgs[1].out_dir, before=before)
    assert [int(r["stage"]) for r in log if r["loss"]] == [1, 2, 3, 3, 4, 4, 4]


def _shipped(name):
    with open(os.path.join(ROOT, "prgflow", "pretrained", name, "config.json"), encoding="utf-8") as f:
        return json.load(f)


SHIPPED = sorted(os.path.basename(os.path.dirname(p)) for p in glob.glob(os.path.join(ROOT, "prgflow", "pretrained", "*", "config.json")))


@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_model_has_the_recipe_that_made_it(name):
    """configs/NAME.yaml re-trains NAME from scratch: its stages add up to the shipped model's steps,
    and its last stage is the shipped run's config."""
    cfgs = load_recipe(os.path.join(ROOT, "configs", f"{name}.yaml"))
    shipped = _shipped(name)
    assert sum(c.end_step for c in cfgs) == shipped["trained_steps"] + shipped.get("warm_start_steps", 0)
    # the published training log covers every stage, on one step axis
    log = read_log(os.path.join(ROOT, "docs", "models", name, "train_log.csv"))
    steps = [int(r["step"]) for r in log]
    assert steps == sorted(steps) and sum(c.end_step for c in cfgs) - 20 < steps[-1]
    assert sorted({int(r["stage"]) for r in log}) == list(range(1, len(cfgs) + 1))
    last = cfgs[-1]
    for key in ("arch", "size", "warps", "resolution", "gamma", "da_strength", "lr", "lr_schedule", "warmup_steps",
                "max_steps", "seed", "batch_size", "grad_clip", "detach_warps", "source", "ema_decay",
                "component_loss_weights"):
        if key in shipped:
            assert getattr(last, key) == shipped[key], (name, key)


def test_publishing_a_continuation_of_a_shipped_model_extends_its_published_log(tmp_path):
    """The shipped model's log comes first and the new stage starts after its steps (read before the
    model's folder is overwritten by the publish itself)."""
    from prgflow.training.publish import publish

    pkg, docs = tmp_path / "pkg", tmp_path / "docs"
    first = recipe_from_dict({**TINY, "max_steps": 10, "out_dir": str(tmp_path / "a")})[0]
    train(first, progress=False)
    publish(first.out_dir, "m", str(pkg), str(docs), n=8)
    cont = recipe_from_dict({**TINY, "max_steps": 10, "out_dir": str(tmp_path / "b"),
                             "init_from": str(pkg / "m" / "model.safetensors")})[0]
    train(cont, progress=False)
    publish(cont.out_dir, "m", str(pkg), str(docs), n=8)
    log = read_log(str(docs / "m" / "train_log.csv"))
    assert [(int(r["stage"]), int(r["step"])) for r in log if r["loss"]] == [(1, 5), (1, 10), (2, 15), (2, 20)]
    with open(pkg / "m" / "config.json", encoding="utf-8") as f:
        shipped = json.load(f)
    assert (shipped["warm_start_steps"], shipped["trained_steps"]) == (10, 10)
