"""Rule tables in the layout of the paper's Tables 1 and 2 (Markdown and CSV).

Rows are the sets of the second input (theta_y), columns those of the first (theta_x); each
cell is the rule's consequent interval [lower, upper] for one output, in mm.
"""

from __future__ import annotations

import csv
import io

from .network import IT2FNN


def _cells(model: IT2FNN, output: int) -> list[list[tuple[float, float]]]:
    if len(model.inputs) != 2:
        raise ValueError("rule tables need a two-input network")
    n_x, n_y = model.rules.shape
    table = [[(0.0, 0.0)] * n_x for _ in range(n_y)]
    for k, (i, j) in enumerate(model.rules.rule_sets):
        table[j][i] = (float(model.weights_lower[k, output]), float(model.weights_upper[k, output]))
    return table


def rule_table_markdown(model: IT2FNN, output: int, digits: int = 4) -> str:
    """One output's rule table as a Markdown table."""
    x, y = model.inputs
    name = model.output_names[output]
    lines = [
        f"| {name} (mm) | " + " | ".join(f"{x.name} {label}" for label in x.labels) + " |",
        "|---" * (x.n_sets + 1) + "|",
    ]
    for label, row in zip(y.labels, _cells(model, output), strict=True):
        cells = " | ".join(f"[{lo:.{digits}f}, {hi:.{digits}f}]" for lo, hi in row)
        lines.append(f"| {y.name} {label} | {cells} |")
    return "\n".join(lines) + "\n"


def rule_table_csv(model: IT2FNN, output: int) -> str:
    """One output's rule table as CSV: one row per theta_y set, lower and upper per column."""
    x, y = model.inputs
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    header = [f"{y.name}\\{x.name}"]
    for label in x.labels:
        header += [f"{label}_lower_mm", f"{label}_upper_mm"]
    writer.writerow(header)
    for label, row in zip(y.labels, _cells(model, output), strict=True):
        writer.writerow([label, *(repr(v) for cell in row for v in cell)])
    return buffer.getvalue()
