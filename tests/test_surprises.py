"""No surprises: every option says what it does, `report results/latest` reports the run the link
names, `--resume` on a folder that is not there is an error naming it."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys

from bench import ROOT
from bench.cli import parser
from tests.doc_commands import fresh_checkout


def test_every_command_and_option_has_help_text():
    p = parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {a.option_strings[0] if a.option_strings else a.dest}"
               for name, sp in sub.choices.items() for a in sp._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    missing += [f"{c.dest}: no help" for c in sub._choices_actions if not c.help]
    assert not missing, "options without help text: " + ", ".join(missing)
    assert len(sub.choices) == 7 == len(sub._choices_actions)  # every command walked


def _trajbench(root, *args):
    return subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True, text=True,
                          cwd=root, env={**os.environ, "PYTHONPATH": str(root)})


def test_resume_of_a_missing_folder_is_an_error_naming_it(tmp_path):
    gone = tmp_path / "no-such-run"
    p = _trajbench(ROOT, "run", "--config", "examples/sweep.toml", "--out", str(gone), "--resume")
    assert p.returncode == 2
    assert p.stderr == f"trajbench: error: --resume: {gone}: no such run folder to continue\n"
    assert not gone.exists()  # nothing started


def test_report_of_results_latest_goes_to_the_run_it_links(tmp_path):
    """results/latest -> 20260101-000000: the report is reports/20260101-000000/, and no
    reports/latest/ duplicate appears."""
    root = fresh_checkout(tmp_path)
    run = root / "results" / "20260101-000000"
    run.mkdir()
    shutil.copy(ROOT / "results" / "baseline.csv", run / "results.csv")
    (run / "meta.json").write_text(json.dumps({"machine": {"cpu": "Test CPU"}}))
    (root / "results" / "latest").symlink_to(run.name)
    p = _trajbench(root, "report", "results/latest")
    assert p.returncode == 0, p.stderr
    assert (root / "reports" / run.name / "report.md").exists()
    assert not (root / "reports" / "latest").exists()
    assert str(root / "reports" / run.name) in p.stdout
