"""Errors split by source image: the frozen sets know which image each pair came from, and
``prgflow eval --per-image`` reports each image's share of a set's errors."""

import json

import numpy as np

from prgflow.cli.main import main
from prgflow.data import frozen_set
from prgflow.data.embedded import EMBEDDED_PHOTOS
from prgflow.evaluation.per_image import per_image_rows
from prgflow.metrics import pair_errors, summarize


def test_frozen_set_names_its_images_and_cycles_through_them():
    fs = frozen_set("gamma1-clean", 14, "embedded:test")
    test_photos = tuple(p.filename for p in EMBEDDED_PHOTOS if p.split == "test")
    assert fs.image_names == test_photos
    assert fs.image_index.tolist() == [i % len(test_photos) for i in range(14)]
    mix = frozen_set("gamma1-clean", 4, "embedded:train+procedural")
    assert mix.image_names[1] == "procedural[0]" and mix.image_names[0].endswith(".png")


def test_per_image_rows_split_the_set_and_find_the_image_that_fails():
    fs = frozen_set("gamma1-clean", 60, "embedded:test")
    pred = fs.labels.copy()
    bad = fs.image_index == 2
    pred[bad] = 0.0  # the identity on image 2's pairs, exact elsewhere
    rows = per_image_rows(pred, fs, {"model": "m", "set": fs.name})
    assert [r["image"] for r in rows] == list(fs.image_names)
    assert sum(r["n"] for r in rows) == len(fs)
    for j, r in enumerate(rows):
        if j == 2:
            e_s, e_t = pair_errors(np.zeros_like(fs.labels[bad]), fs.labels[bad])
            assert r["e_scale"] == np.median(e_s) > 1.0 and r["e_trans"] == np.median(e_t)
        else:
            assert r["e_scale"] == 0.0 and r["e_trans"] == 0.0 and r["failure_rate"] == 0.0
    # the whole set's failure rate is the pair-weighted mean of the images'
    whole = summarize(pred, fs.labels)
    assert np.isclose(whole.failure_rate, sum(r["failure_rate"] * r["n"] for r in rows) / len(fs))


def test_eval_cli_per_image_for_a_network_and_a_classical_baseline(tmp_path, capsys):
    for model in ("fft", "vanilla4-t2s2-small-half"):
        out = tmp_path / f"{model}.json"
        assert main(["eval", model, "--n", "12", "--sets", "gamma1-clean", "--per-image", "--json", str(out)]) == 0
        rows = json.loads(out.read_text())
        assert rows[0]["model"] == model and "image" not in rows[0] and rows[0]["n"] == 12
        assert [r["n"] for r in rows[1:]] == [2] * 6 and all(r["set"] == "gamma1-clean" for r in rows[1:])
        printed = capsys.readouterr().out
        assert "rocket.jpg" in printed and " all " in printed
