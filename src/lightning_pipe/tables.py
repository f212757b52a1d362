"""Write one table three ways: CSV (for machines), Markdown (for notes) and LaTeX (for the paper)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from lightning_pipe.atomic import write_text_atomic


def md_escape(text: str) -> str:
    """A Markdown table cell: a ``|`` (``Mean |k − k*|``) would split it in two, and a
    line break would end the row."""
    return " ".join(text.replace("|", "\\|").splitlines())


#: Characters LaTeX reads as commands, and the Unicode the tables print, which pdflatex
#: with the paper's OT1 fonts cannot set (μ, ∞ stop the build; <, >, | print as ¡, ¿, —).
_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#",
        "$": r"\$", "{": r"\{", "}": r"\}", "^": r"\textasciicircum{}",
        "~": r"\textasciitilde{}", "<": r"\textless{}", ">": r"\textgreater{}",
        "|": r"\textbar{}", "±": r"$\pm$", "→": r"$\rightarrow$", "μ": r"$\mu$",
        "∞": r"$\infty$", "−": r"$-$", "≥": r"$\geq$", "≤": r"$\leq$", "×": r"$\times$",
        "–": "--", "—": "---", "ρ": r"$\rho$", "λ": r"$\lambda$", "Δ": r"$\Delta$",
        "·": r"$\cdot$", "²": r"$^2$", "≈": r"$\approx$", "′": "'"}


def tex_escape(text: str) -> str:
    """Text as pdflatex sets it, character by character (one pass: no escape is escaped)."""
    return "".join(_TEX.get(ch, ch) for ch in text)


def write_table(df: pd.DataFrame, stem: str | Path, caption: str = "",
                float_format: str = "{:.3f}") -> list[Path]:
    """Write ``stem``.csv, ``stem``.md and ``stem``.tex; return the paths written."""
    stem = Path(stem)
    shown = df.copy()
    for col in shown.columns:
        if pd.api.types.is_float_dtype(shown[col]):
            shown[col] = shown[col].map(lambda v: "" if pd.isna(v) else float_format.format(v))
    shown = shown.astype(str)
    header = "| " + " | ".join(md_escape(str(c)) for c in shown.columns) + " |"
    rule = "|" + "|".join("---" for _ in shown.columns) + "|"
    rows = ["| " + " | ".join(md_escape(v) for v in r) + " |"
            for r in shown.itertuples(index=False)]
    md = "\n".join(([f"**{caption}**", ""] if caption else []) + [header, rule, *rows]) + "\n"

    cols = "l" + "c" * (len(shown.columns) - 1)
    lines = [r"\begin{table}[t]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{tex_escape(caption)}}}")
    lines += [rf"\begin{{tabular}}{{{cols}}}", r"\toprule",
              " & ".join(tex_escape(str(c)) for c in shown.columns) + r" \\", r"\midrule"]
    lines += [" & ".join(tex_escape(v) for v in r) + r" \\" for r in shown.itertuples(index=False)]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    # with_name, not with_suffix: a stem with a dot (budget.v2) keeps its whole name
    paths = [stem.with_name(f"{stem.name}{ext}") for ext in (".csv", ".md", ".tex")]
    write_text_atomic(paths[0], df.to_csv(index=False))
    write_text_atomic(paths[1], md)
    write_text_atomic(paths[2], "\n".join(lines) + "\n")
    return paths
