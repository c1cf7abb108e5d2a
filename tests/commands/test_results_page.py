"""docs/results.md is the page `python -m benchmarks.report` makes from the
benchmarks' records, and every record says how, where and when it was made."""

import pathlib

from benchmarks.records import RESULTS_DIR, read_records
from benchmarks.report import RESULTS_PAGE, results_markdown


def test_every_record_names_its_command_machine_load_and_date():
    records = read_records()
    assert records, f"no records in {RESULTS_DIR}"
    for r in records:
        for key in ("title", "command", "machine", "load", "date"):
            assert str(r[key]).strip(), (r["name"], key)
        assert r["rows"] and all(len(row) == len(r["header"]) for row in r["rows"]), r["name"]


def test_the_results_page_is_generated_from_the_records():
    assert pathlib.Path(RESULTS_PAGE).read_text(encoding="utf-8") == results_markdown(
        read_records()
    ), "docs/results.md is not current: run python -m benchmarks.report"
