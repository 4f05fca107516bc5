"""The paper's network at work: its rule tables and its outputs at the four start angles."""

from __future__ import annotations

import numpy as np

from . import paper_model
from .tables import rule_table_markdown

PAPER_STARTS_DEG = ((5.8, 2.7), (-5.6, -2.6), (5.0, 5.0), (-5.0, -5.0))


def main() -> None:
    model = paper_model()
    t1 = model.to_t1()
    for output in range(model.n_outputs):
        print(f"Table {output + 1}: rule table for {model.output_names[output]}\n")
        print(rule_table_markdown(model, output))
    print("| theta (deg) | T2FNN u (mm) | type-reduced interval (mm) | T1FNN u (mm) |")
    print("|---|---|---|---|")
    for theta in PAPER_STARTS_DEG:
        u = model.predict(np.array(theta))
        lower, upper = model.predict_interval(np.array(theta))
        interval = ", ".join(f"[{lo:.2f}, {hi:.2f}]" for lo, hi in zip(lower, upper, strict=True))
        u1 = t1.predict(np.array(theta))
        print(f"| {theta} | ({u[0]:.2f}, {u[1]:.2f}) | {interval} | ({u1[0]:.2f}, {u1[1]:.2f}) |")


if __name__ == "__main__":
    main()
