"""SWAP model: the paper's tables, rho, the recommender and its CLI."""

import json

import numpy as np
import pytest

from prgflow.cli.main import main
from prgflow.errors import InputError
from prgflow.swap import BOARDS, Budget, board, budget_for_quadrotor, momentum_hover_power, predicted_rho, quadrotor_table, recommend, rho
from prgflow.swap.inputs import fps_from_speed_json, parse_board_spec, parse_fps
from prgflow.swap.plots import plot_power_pies, power_split
from prgflow.swap.recommend import FpsEntry


def test_tables_transcribed_completely():
    quads = quadrotor_table()
    assert [q.size_mm for q in quads] == [75, 120, 160, 210, 360, 500, 650]
    assert len(BOARDS) == 7
    assert BOARDS["nanopi"].weight_g == 7 and BOARDS["nanopi"].volume_cm3 == pytest.approx(40 * 40 * 3 / 1000)
    assert BOARDS["laptop"].max_power_w == 180


def test_rho_from_the_table_matches_the_printed_column():
    # the printed powers are rounded to 1 W, so the recomputed ratio agrees to about 0.02
    for q in quadrotor_table():
        assert rho(q.auto_hover_power_w, q.hover_power_w) == pytest.approx(q.rho_printed, abs=0.025), q.size_mm


def test_momentum_theory_scales_as_mass_to_three_halves():
    p1 = momentum_hover_power(500.0, 127.0)
    assert momentum_hover_power(1000.0, 127.0) / p1 == pytest.approx(2**1.5)
    # closed form: T = 0.5 kg g / 4 per rotor, A = pi r^2
    t = 0.5 * 9.81 / 4
    assert p1 == pytest.approx(4 * t**1.5 / np.sqrt(2 * 1.225 * np.pi * 0.0635**2))


def test_predicted_rho_against_the_papers_frames():
    assert predicted_rho(1000, 0, 0, 100) == 1.0
    power = {"Nano Pi": 10, "Nano Pi + Coral USB": 14.5, "Coral Dev Board": 10, "NVIDIA Jetson TX2": 15}
    for q in quadrotor_table():
        if q.computing_board in power:  # boards whose power Table HardwarePlatforms gives
            est = predicted_rho(q.total_weight_g, q.computer_weight_g, power[q.computing_board], q.hover_power_w)
            assert est == pytest.approx(q.rho_printed, rel=0.10), q.size_mm
    with pytest.raises(InputError):
        predicted_rho(100, 150, 1, 10)


def test_board_stacks_add_up():
    s = board("nanopi+coral-usb")
    assert s.weight_g == 27 and s.max_power_w == 14.5
    with pytest.raises(InputError, match="unknown board"):
        board("raspberry")


def _entries():
    return [
        FpsEntry("nanopi", "a", "int8", 40.0),
        FpsEntry("nanopi+coral-usb", "a", "edgetpu", 300.0),
        FpsEntry("tx2", "b", "fp32", 900.0),
        FpsEntry("nanopi", "c", "fp32", 500.0),
    ]


def test_recommend_applies_the_papers_rule():
    boards = {**BOARDS, "nanopi+coral-usb": board("nanopi+coral-usb")}
    errors = {"a": 2.2, "b": 1.0, "c": 3.1}
    rec = recommend(budget_for_quadrotor(160), _entries(), boards, errors)
    # tx2 is fastest but too heavy; c is fast but above 2.5 px; so the Coral stack wins
    assert rec.best.entry.runtime == "edgetpu"
    why = {c.entry.model + c.entry.runtime: c.rejected for c in rec.candidates}
    assert any("weight" in r for r in why["bfp32"]) and any("error" in r for r in why["cfp32"])
    assert "best:" in rec.explain()[-1]
    # without a budget the TX2 wins; with an error table that rejects everything, nothing does
    assert recommend(Budget(), _entries(), boards, errors).best.entry.model == "b"
    assert recommend(Budget(), _entries(), boards, {"a": 9, "b": 9, "c": 9}).best is None
    assert recommend(Budget(), _entries(), boards, {"a@int8": 1.0}).best.entry.runtime == "int8"


def test_quadrotor_budget_and_bad_input():
    assert budget_for_quadrotor(100).weight_g == 7  # the 75 mm frame's Nano Pi
    assert budget_for_quadrotor(650).weight_g == 1300
    with pytest.raises(InputError, match="smallest"):
        budget_for_quadrotor(50)
    with pytest.raises(InputError, match="unknown"):
        recommend(Budget(), [FpsEntry("mystery", "a", "x", 1.0)], BOARDS, {})
    with pytest.raises(InputError):
        parse_fps("nanopi-a-40")
    with pytest.raises(InputError):
        parse_board_spec("pc:weight=3")
    assert parse_board_spec("pc:weight=3,volume=4,power=5").max_power_w == 5


def test_fps_from_speed_json_takes_the_best_thread_count(tmp_path):
    rows = [dict(model="m", runtime="ort", threads=t, batch=b, pairs_per_s=f) for t, b, f in ((1, 1, 100.0), (2, 1, 150.0), (2, 32, 999.0))]
    rows.append(dict(kind="classical", model="orb", runtime="cv", threads=1, batch=1, pairs_per_s=5.0))
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"rows": rows}))
    (e,) = fps_from_speed_json(str(p), "this-cpu")
    assert (e.model, e.fps, e.source) == ("m", 150.0, "measured")


def test_power_split_is_consistent_and_plots(tmp_path):
    for r in power_split():
        assert r["motors_w"] + r["overhead_w"] == pytest.approx(r["total_w"])
    assert power_split()[3]["efficiency_g_per_w"] == pytest.approx(536 / 106)
    out = tmp_path / "pies.png"
    plot_power_pies(str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_recommend(capsys, tmp_path):
    args = ["recommend", "--size", "75", "--fps", "nanopi:a@int8=40", "--fps", "tx2:a=900", "--error", "a=2.0",
            "--plot", str(tmp_path / "w.png")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "best: a [int8] on NanoPi" in out and "weight 200 g > 7 g" in out
    assert (tmp_path / "w.png").stat().st_size > 1000
    assert main(["recommend", "--fps", "nanopi:a=40", "--error", "a=3"]) == 1
    assert main(["recommend", "--fps", "nanopi:a=40", "--error", "a"]) == 2  # bad input: one clear line
