"""A study from Python gives the CLI's rows; Ctrl-C stops it cleanly (finished
cells kept, no worker left, none recorded as failed) and resume completes it."""
import csv
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest

import reglab
from conftest import CAPTURE1, PIPELINES, run_cli

NUMERIC = {"x", "value", "seconds"}


def write_study(tmp_path, degrees=(5, 40)):
    f = tmp_path / "study.yaml"
    f.write_text(textwrap.dedent(f"""\
        reglab: 1
        study: py-small
        seed: 3
        data:
          - {{files: {{paths: [{CAPTURE1}]}}, pairs: moved_copy, label: capture copies}}
        experiments:
          - name: repeatability
            kind: repeatability
            transforms:
              - {{rotate: {{axis: [z], degrees: [{', '.join(map(str, degrees))}]}}}}
              - {{translate: {{random: [0.5m]}}}}
            matrix: {{base: {PIPELINES / 'studies' / 'base-2cm.yaml'}, detector: [iss3d]}}
        """))
    return f


def csv_rows(path):
    """results.csv as the module's rows: numbers as floats, '' as None (missing)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            for k in NUMERIC:
                r[k] = float(r[k]) if r[k] != "" else None
            r["repeat"] = int(r["repeat"])
            rows.append(r)
    return rows


def without_seconds(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_python_study_gives_the_cli_rows(tmp_path):
    study = write_study(tmp_path)
    seen = []
    summary = reglab.study(study, tmp_path / "py", jobs=2, progress=seen.append)
    assert summary["ok"] == summary["cells"] == 3 and summary["failed"] == 0
    assert seen[0]["done"] == 0 and seen[-1]["done"] == seen[-1]["total"] == 3 and seen[-1]["last"]
    assert run_cli("study", study, "-o", tmp_path / "cli", "--jobs", "2", "-q").returncode == 0
    py_rows = reglab.load_results(tmp_path / "py", as_frame=False)
    cli_rows = csv_rows(tmp_path / "cli" / "results.csv")
    assert len(py_rows) > 3 * 30 and list(py_rows[0]) == reglab.RESULT_COLUMNS
    assert without_seconds(py_rows) == without_seconds(cli_rows)  # every value, every bit
    assert py_rows == csv_rows(tmp_path / "py" / "results.csv")  # the module's rows are its own CSV's
    frame = reglab.load_results(tmp_path / "cli")
    assert list(frame.columns) == reglab.RESULT_COLUMNS and len(frame) == len(cli_rows)
    assert set(frame["metric"]) == {r["metric"] for r in cli_rows}


def test_ctrl_c_stops_cleanly_and_resume_completes(tmp_path):
    study = write_study(tmp_path, degrees=(5, 10, 20, 40))
    out = tmp_path / "out"
    # a terminal's Ctrl-C: SIGINT to the whole process group, after the first cell
    script = textwrap.dedent(f"""\
        import os, signal, sys
        import reglab
        def progress(p):
            if p["done"] == 1 and p["last"]:
                os.killpg(os.getpgid(0), signal.SIGINT)
        try:
            reglab.study({str(study)!r}, {str(out)!r}, jobs=1, progress=progress)
            print("FINISHED")
        except KeyboardInterrupt:
            try:
                os.waitpid(-1, os.WNOHANG)
                print("WORKERS LEFT")
            except ChildProcessError:
                print("INTERRUPTED")
        """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, start_new_session=True,
                       timeout=600)
    assert p.stdout.strip() == "INTERRUPTED", p.stdout + p.stderr
    with sqlite3.connect(out / "results.sqlite") as db:
        status = [s for (s,) in db.execute("SELECT status FROM cells")]
    assert 1 <= len(status) < 5 and set(status) == {"ok"}  # kept, and no cell failed by the signal
    summary = reglab.study(study, out, jobs=2, resume=True)
    assert summary["skipped"] == len(status) and summary["ok"] + summary["skipped"] == 5
    assert run_cli("study", study, "-o", tmp_path / "cli", "--jobs", "2", "-q").returncode == 0
    assert without_seconds(reglab.load_results(out, as_frame=False)) == without_seconds(
        csv_rows(tmp_path / "cli" / "results.csv"))


def test_progress_exception_stops_the_study(tmp_path):
    study = write_study(tmp_path)

    class Stop(Exception):
        pass

    def progress(p):
        if p["done"] >= 1:
            raise Stop("enough")

    with pytest.raises(Stop, match="enough"):
        reglab.study(study, tmp_path / "o", jobs=1, progress=progress)
    assert 1 <= len(reglab.load_results(tmp_path / "o", as_frame=False)) and not (tmp_path / "o" / "report.md").exists()
