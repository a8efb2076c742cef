from __future__ import annotations

import json
import subprocess
import sys

import pytest

from torch_explore.cli import main


def test_demo_writes_figure_and_summary(tmp_path):
    assert main(["demo", "--out", str(tmp_path / "d"), "--quiet"]) == 0
    png = tmp_path / "d" / "demo.png"
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert set(summary["maps"]) == {"maze", "unstructured"}
    for info in summary["maps"].values():
        assert info["entropy_before_bits"] == info["shape_cells"][0] * info["shape_cells"][1]
        assert 0 < info["information_gained_bits"] < 1000
        assert 0 < info["beams_hit"] <= 360


def test_bad_arguments_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(["demo", "--out", str(tmp_path), "--maps", "atlantis"])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "atlantis" in err[0]
    assert main(["demo", "--out", str(tmp_path), "--resolution", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "resolution" in err[0] and "Traceback" not in err[0]


def test_console_script_runs():
    out = subprocess.run(
        [sys.executable, "-m", "torch_explore.cli", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0 and "torch-explore" in out.stdout
