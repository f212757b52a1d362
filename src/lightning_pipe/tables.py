"""Write one table three ways: CSV (for machines), Markdown (for notes) and LaTeX (for the paper)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from lightning_pipe.atomic import write_text_atomic


def write_table(df: pd.DataFrame, stem: str | Path, caption: str = "",
                float_format: str = "{:.3f}") -> list[Path]:
    """Write ``stem``.csv, ``stem``.md and ``stem``.tex; return the paths written."""
    stem = Path(stem)
    shown = df.copy()
    for col in shown.columns:
        if pd.api.types.is_float_dtype(shown[col]):
            shown[col] = shown[col].map(lambda v: "" if pd.isna(v) else float_format.format(v))
    shown = shown.astype(str)
    header = "| " + " | ".join(str(c) for c in shown.columns) + " |"
    rule = "|" + "|".join("---" for _ in shown.columns) + "|"
    rows = ["| " + " | ".join(r) + " |" for r in shown.itertuples(index=False)]
    md = "\n".join(([f"**{caption}**", ""] if caption else []) + [header, rule, *rows]) + "\n"

    def tex_escape(s: str) -> str:
        for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"),
                     ("#", r"\#"), ("±", r"$\pm$"), ("→", r"$\rightarrow$")):
            s = s.replace(a, b)
        return s

    cols = "l" + "c" * (len(shown.columns) - 1)
    lines = [r"\begin{table}[t]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{tex_escape(caption)}}}")
    lines += [rf"\begin{{tabular}}{{{cols}}}", r"\toprule",
              " & ".join(tex_escape(str(c)) for c in shown.columns) + r" \\", r"\midrule"]
    lines += [" & ".join(tex_escape(v) for v in r) + r" \\" for r in shown.itertuples(index=False)]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    paths = [stem.with_suffix(".csv"), stem.with_suffix(".md"), stem.with_suffix(".tex")]
    write_text_atomic(paths[0], df.to_csv(index=False))
    write_text_atomic(paths[1], md)
    write_text_atomic(paths[2], "\n".join(lines) + "\n")
    return paths
