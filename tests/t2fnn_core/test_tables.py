"""Rule tables in the paper's layout."""

from __future__ import annotations

import csv
import io

from t2fnn_core import paper_model
from t2fnn_core.presets import TABLE_1_UX_MM, TABLE_2_UY_MM
from t2fnn_core.tables import rule_table_csv, rule_table_markdown


def test_markdown_reproduces_the_papers_tables() -> None:
    model = paper_model()
    for output, table in enumerate((TABLE_1_UX_MM, TABLE_2_UY_MM)):
        lines = rule_table_markdown(model, output).splitlines()
        assert len(lines) == 2 + 5
        for row, line in zip(table, lines[2:], strict=True):
            for lo, hi in row:
                assert f"[{lo:.4f}, {hi:.4f}]" in line


def test_csv_round_trips_every_cell() -> None:
    model = paper_model()
    rows = list(csv.reader(io.StringIO(rule_table_csv(model, 1))))
    assert rows[0][0] == "theta_y\\theta_x" and rows[0][1] == "NB_lower_mm"
    for j, row in enumerate(rows[1:]):
        values = [float(v) for v in row[1:]]
        expected = [v for cell in TABLE_2_UY_MM[j] for v in cell]
        assert values == expected
