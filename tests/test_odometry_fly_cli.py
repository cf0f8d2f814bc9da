"""``prgflow fly`` end to end on a short simulated flight, and its errors."""

import json

from prgflow.cli.main import main

REQUIRED = {"trajectory", "length_m", "rmse_m", "err_x_m", "err_y_m", "err_z_m", "alignment", "frames_per_s"}


def test_fly_writes_rows_tum_files_and_a_plot(tmp_path, capsys):
    out, js = tmp_path / "fly", tmp_path / "rows.json"
    rc = main(["fly", "--trajectory", "line", "--duration", "4", "--estimator", "oracle", "--out", str(out), "--json", str(js)])
    assert rc == 0
    rows = json.loads(js.read_text())["rows"]
    assert len(rows) == 1 and REQUIRED <= set(rows[0])
    assert rows[0]["alignment"] == "posyaw" and rows[0]["rmse_m"] < 0.03
    est = (out / "line-oracle-est.txt").read_text().splitlines()
    assert est[0].startswith("#") and len(est[1].split()) == 8  # TUM: t x y z qx qy qz qw
    assert (out / "line-oracle.png").stat().st_size > 10_000
    assert "paper X" in capsys.readouterr().out  # the paper's numbers sit beside ours


def test_fly_unknown_estimator_is_one_clear_line(capsys):
    assert main(["fly", "--estimator", "no-such-net"]) == 2
    err = capsys.readouterr().err
    assert "px4flow" in err and "Traceback" not in err
