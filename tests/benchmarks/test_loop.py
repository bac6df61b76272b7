"""``cosam bench loop``: the smoke run over every scenario (warm-up ticks left out, the docs
table written between its markers), and the statistics and table of its records."""

import json

import pytest

from benchmarks import loop
from benchmarks.loop import DOCS_BEGIN, DOCS_END, SCENARIOS, WARMUP_TICKS, summarise, table, tick_ok
from cosam.cli import main


def test_quick_run_of_every_scenario_writes_its_outputs_and_the_docs_table(capsys, tmp_path):
    docs = tmp_path / "page.md"
    docs.write_text(f"# Page\n\nbefore\n\n{DOCS_BEGIN}\nold table\n{DOCS_END}\n\nafter\n")
    argv = ["bench", "loop", "--quick", "--no-progress", "--out", str(tmp_path)]
    assert main([*argv, "--docs", str(docs)]) == 0
    capsys.readouterr()
    records = json.loads((tmp_path / "loop.json").read_text())["records"]
    assert {(r["scenario"], r["fingers"], r["physics"]) for r in records} == {
        (name, fingers, physics) for name, fingers in SCENARIOS.items() for physics in (False, True)
    }
    for record in records:
        assert tick_ok(record), record
        assert not record["dropped"] and record["method"] == "bhm-newton"
        # The warm-up ticks are not measured (and the physics run's first has no previous stamp).
        assert record["samples"] == record["ticks"] - WARMUP_TICKS - (1 if record["physics"] else 0)
        assert record["physics"] == ("real_time_factor" in record and "sensing" in record)
        assert 0 < record["real_time_factor"] < 10
        assert ("feedforward (rest)" in record) == (record["scenario"] == "allegro-like")
    text = docs.read_text()
    assert text.startswith("# Page\n\nbefore\n\n") and text.endswith(f"{DOCS_END}\n\nafter\n")
    assert "old table" not in text and "| force generation |" in text
    assert "cosam bench loop --quick --scenarios section-5,three-finger,allegro-like" in text
    assert "load average" in text


def test_docs_without_the_markers_is_one_line_error(capsys, tmp_path):
    docs = tmp_path / "page.md"
    docs.write_text("# no markers\n")
    records = [_record(summarise(_ticks()))]
    with pytest.raises(ValueError, match="no '<!-- cosam bench loop: begin -->'"):
        loop.write_docs(records, "machine", "command", docs)
    assert docs.read_text() == "# no markers\n"


@pytest.mark.parametrize("argv", [["--scenarios", "nope"], ["--scenarios", ","]])
def test_bad_scenarios(capsys, tmp_path, argv):
    assert main(["bench", "loop", *argv, "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosam bench: error: --scenarios") and err.count("\n") == 1


def _ticks():
    return [
        {"step": 1e-4 * (1 + i % 7), "tick": 1e-3 * (1 + i % 7), "sensing": 1e-5}
        for i in range(200)
    ]


def _record(summary):
    return {
        "scenario": "three-finger",
        "fingers": 3,
        "method": "socp",
        "physics": True,
        "samples": 200,
        "dropped": False,
        "real_time_factor": 0.5,
        **summary,
    }


def test_summary_reports_p99_and_the_table_the_real_time_factor():
    ticks = _ticks()
    summary = summarise(ticks)
    assert summary["tick"]["p99_s"] == pytest.approx(7e-3)
    assert summary["tick"]["median_s"] == pytest.approx(4e-3)
    # Without a separate controller time the controller is the step; the rest is the tick's.
    assert summary["controller"]["median_s"] == pytest.approx(4e-4)
    assert summary["physics + harness (rest)"]["median_s"] == pytest.approx(4e-3 - 4e-4 - 1e-5)
    assert "feedforward (rest)" not in summary
    text = table([_record(summary)])
    assert "| tick | 4 ms / 7 ms (100%) |" in text and "real-time factor | 0.50" in text


def test_feedforward_rest_is_the_controller_outside_step():
    ticks = [{"step": 1e-4, "controller": 1.5e-4, "tick": 1.5e-4} for _ in range(50)]
    summary = summarise(ticks, feedforward=True)
    assert summary["feedforward (rest)"]["median_s"] == pytest.approx(5e-5)


def test_a_run_without_measured_ticks_still_makes_a_record_and_a_table():
    summary = summarise([])
    record = {**_record(summary), "samples": 0, "dropped": True}
    assert summary["control_rate_hz"] != summary["control_rate_hz"]  # NaN
    assert not tick_ok(record)
    assert "| tick | – |" in table([record]) and "0 (dropped)" in table([record])
