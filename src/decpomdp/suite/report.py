"""The suite's tables and figure, made from its records alone (docs/benchmarks.md is this
module's output: ``decpomdp benchmark --report DIR``).

For each criterion: a table of values (problems as rows, one column per method family),
a table of normalised scores, ``(v - random) / (top - random)`` with ``top`` the
centralized bound's upper end (the MMDP's value where there is no bound), and the gap of
each learner to the best decentralized value found; then every row, skipped ones with
their reason, and the checks.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

__all__ = ["summary_markdown", "normalised", "best_decentralized", "write_report",
           "write_figure", "group_rows", "fmt", "fmt_score", "headline", "paper_gaps",
           "runs_preamble",
           "LEARNER_METHODS"]

#: The sampled rows whose normalised scores the report tabulates, in column order.
LEARNER_METHODS = ("paper", "tuned", "robust", "factored", "factored-difference", "init")
#: Within this much (normalised) of the best decentralized value, a learner "comes close".
CLOSE = 0.05


def fmt(value: float | None, stderr: float | None = None) -> str:
    """A value for a table: 3 decimals (4 significant digits below 1), ``± stderr``."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    text = f"{value:.3f}" if abs(value) >= 1 or value == 0 else f"{value:.4g}"
    if stderr is not None:
        text += f" ± {stderr:.3f}" if abs(stderr) >= 1e-3 or stderr == 0 else f" ± {stderr:.2g}"
    return text


def fmt_score(value: float | None) -> str:
    """A normalised score (or a gap) for a table: two decimals."""
    return "–" if value is None else f"{value:.2f}"


def group_rows(records: list[dict]) -> dict[tuple[str, str], dict[str, dict]]:
    """``{(problem, criterion): {method: record}}`` in suite order."""
    out: dict[tuple[str, str], dict[str, dict]] = defaultdict(dict)
    for r in records:
        out[(r["problem"], r["criterion"])][r["method"]] = r
    return out


def _ok(r: dict | None) -> bool:
    return r is not None and r.get("status") == "ok" and r.get("value") is not None


def _top(rows: dict[str, dict]) -> tuple[float | None, str | None]:
    bounds = [r for r in rows.values() if r["kind"] == "bound" and _ok(r) and r.get("upper")
              is not None]
    if bounds:
        return min(float(r["upper"]) for r in bounds), "bound"
    mmdps = [r for r in rows.values() if r["kind"] == "mmdp" and _ok(r)]
    if mmdps:
        return min(float(r["value"]) for r in mmdps), "mmdp"
    return None, None


def _random(rows: dict[str, dict]) -> float | None:
    randoms = [r for r in rows.values() if r["kind"] == "random" and _ok(r)]
    return float(randoms[0]["value"]) if randoms else None


def normalised(rows: dict[str, dict], value: float | None) -> float | None:
    """``(value - random) / (top - random)`` for one group, or ``None`` without both ends."""
    low, (top, _) = _random(rows), _top(rows)
    if value is None or low is None or top is None or not top > low:
        return None
    return (float(value) - low) / (top - low)


def best_decentralized(rows: dict[str, dict], checks: list[dict] | None = None) -> dict | None:
    """The decentralized row with the highest value (learners' means included), leaving out
    a row that ``checks`` found above an upper bound (it cannot be a decentralized value)."""
    over = {(c["problem"], c["criterion"], c["method"]) for c in checks or ()
            if not c["passed"] and c["check"] == "decentralized <= upper bounds"}
    found = [r for r in rows.values() if r.get("decentralized") and _ok(r)
             and (r["problem"], r["criterion"], r["method"]) not in over]
    return max(found, key=lambda r: float(r["value"])) if found else None


def decentralized_rows(rows: dict[str, dict]) -> dict[str, dict]:
    """``rows`` without the learners whose beliefs condition on the reward (``tuned``): their
    records say ``decentralized: true`` (by kind), but their test runs read the team reward,
    which no Dec-POMDP policy observes (docs/guide/benchmarks.md)."""
    return {m: r for m, r in rows.items()
            if not (r.get("learner") or {}).get("reward_beliefs")}


def _family(rows: dict[str, dict], kind: str) -> dict | None:
    found = [r for r in rows.values() if r["kind"] == kind and _ok(r)]
    return max(found, key=lambda r: float(r["value"])) if found else None


_COLUMNS = (("random", "random"), ("init", "init"), ("paper", "paper"), ("tuned", "tuned"),
            ("robust", "robust"), ("factored", "factored"),
            ("factored-difference", "factored-difference"))
_FAMILIES = (("MBDP (best)", "mbdp"), ("JESP", "jesp"), ("exact", "exact"),
             ("FB-HSVI", "fbhsvi"), ("controllers (best)", "controllers"))


def _values_table(groups, criterion: str) -> list[str]:
    head = (["problem", "H", "γ"] + [c for c, _ in _COLUMNS] + [c for c, _ in _FAMILIES]
            + ["decentralized upper (FB-HSVI)", "bound [lower, upper]", "MMDP", "known optimum"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (problem, crit), rows in groups.items():
        if crit != criterion:
            continue
        any_row = next(iter(rows.values()))
        if any_row["horizon"] is None:
            lines.append(f"| {problem} | – | – | " + " | ".join(
                ["skipped: " + any_row["reason"]] + [""] * (len(head) - 4)) + " |")
            continue
        cells = [problem, str(any_row["horizon"]), f"{any_row['discount']:g}"]
        for _, method in _COLUMNS:
            r = rows.get(method)
            cells.append(fmt(r["value"], r.get("stderr")) if _ok(r) else "–")
        for _, kind in _FAMILIES:
            r = _family(rows, kind)
            cells.append(_planner_cell(r, rows, kind))
        cells.append(fmt(_decentralized_upper(rows)))
        bound = _family(rows, "bound")
        cells.append(f"[{fmt(bound['value'])}, {fmt(bound.get('upper'))}]" if bound else "–")
        mmdp = _family(rows, "mmdp")
        cells.append(fmt(mmdp["value"]) if mmdp else "–")
        cells.append(fmt(any_row.get("published")))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _decentralized_upper(rows: dict[str, dict]) -> float | None:
    """The least FB-HSVI upper bound of the group: a bound on every decentralized policy."""
    uppers = [float(r["upper"]) for r in rows.values()
              if r["kind"] == "fbhsvi" and _ok(r) and r.get("upper") is not None]
    return min(uppers) if uppers else None


def _planner_cell(r: dict | None, rows: dict[str, dict], kind: str) -> str:
    if kind == "exact":
        exact = next((x for x in rows.values() if x["kind"] == "exact"), None)
        if exact is None or exact.get("status") != "ok":
            return "–"
        if exact.get("value") is None:
            return f"proven to h = {exact.get('longest_proven', 0)}"
        return fmt(exact["value"]) + ("" if exact.get("optimal") else " (not proven)")
    if r is None:
        return "–"
    if kind == "fbhsvi":  # the policy's value, and the decentralized bound where not proven
        return fmt(r["value"]) + ("" if r.get("optimal") else f" (≤ {fmt(r.get('upper'))})")
    label = "" if kind == "jesp" else f" ({r['method']})"
    return fmt(r["value"]) + label


def _normalised_table(groups, criterion: str, checks: list[dict]) -> list[str]:
    head = (["problem"] + [f"{m} (normalised)" for m in LEARNER_METHODS]
            + ["best decentralized", "its score", "paper's gap", "top end"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (problem, crit), rows in groups.items():
        if crit != criterion or next(iter(rows.values()))["horizon"] is None:
            continue
        best = best_decentralized(rows, checks)
        best_n = normalised(rows, best["value"]) if best else None
        cells = [problem]
        for method in LEARNER_METHODS:
            r = rows.get(method)
            cells.append(fmt_score(normalised(rows, r["value"])) if _ok(r) else "–")
        cells.append(f"{best['method']}: {fmt(best['value'])}" if best else "–")
        cells.append(fmt_score(best_n))
        paper = rows.get("paper")
        gap = (best_n - normalised(rows, paper["value"])
               if _ok(paper) and best_n is not None and normalised(rows, paper["value"])
               is not None else None)
        cells.append(fmt_score(gap))
        cells.append(_top(rows)[1] or "–")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def paper_gaps(records: list[dict], criterion: str,
               checks: list[dict] | None = None) -> list[tuple[str, float]]:
    """``(problem, gap)``: the paper learner's normalised gap to the best decentralized
    value found (:func:`best_decentralized`), per problem at ``criterion``, largest first."""
    out = []
    for (problem, crit), rows in group_rows(records).items():
        if crit != criterion:
            continue
        best, paper = best_decentralized(rows, checks), rows.get("paper")
        if best is None or not _ok(paper):
            continue
        b, p = normalised(rows, best["value"]), normalised(rows, paper["value"])
        if b is not None and p is not None:
            out.append((problem, b - p))
    return sorted(out, key=lambda x: -x[1])


def _all_rows(records: list[dict], criterion: str) -> list[str]:
    head = ["problem", "method", "value", "95% CI / upper", "budget", "work", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in records:
        if r["criterion"] != criterion or r["horizon"] is None:
            continue
        if r.get("status") in ("skipped", "error"):
            lines.append(f"| {r['problem']} | {r['method']} | {r['status']} | | | | "
                         f"{r['reason']} |")
            continue
        if r.get("sampled"):
            ci = f"[{fmt(r['ci95'][0])}, {fmt(r['ci95'][1])}] (n = {r['n']})"
        else:
            ci = fmt(r.get("upper")) if r.get("upper") is not None else ""
        work = f"{r['work']:,} {r.get('work_unit', '')}" if r.get("work") is not None else ""
        if r.get("sampled"):
            work = f"{r.get('steps_per_trial', 0):,} steps/trial"
        note = r.get("note", "")
        if r.get("optimal"):
            note = ("optimal. " + note).strip()
        if r.get("kind") == "exact" and r.get("proven"):
            note += f" proven: h ≤ {r['longest_proven']}"
        lines.append(f"| {r['problem']} | {r['method']} | {fmt(r.get('value'))} | {ci} | "
                     f"{r.get('budget') or 'none'} | {work} | {note.strip()} |")
    return lines


def _criteria(records: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["criterion"] for r in records))


def summary_markdown(records: list[dict], checks: list[dict], title: str = "suite",
                     figure: str | None = None, preamble: str = "") -> str:
    """The report's markdown: per criterion, values, normalised scores and every row;
    then the checks."""
    groups = group_rows(records)
    lines = [f"# Suite benchmark: {title}", ""]
    if preamble:
        lines += [preamble, ""]
    failed = [c for c in checks if not c["passed"]]
    lines += [f"Checks: {len(checks) - len(failed)} of {len(checks)} passed"
              + (f"; **{len(failed)} failed** (listed at the end)." if failed else "."), ""]
    if figure:
        lines += [f"![Normalised scores per problem]({figure})", ""]
    for criterion in _criteria(records):
        lines += [f"## Criterion `{criterion}`", "", "### Values", ""]
        lines += _values_table(groups, criterion)
        lines += ["", "### Normalised scores (0 = uniform random, 1 = the top end)", ""]
        lines += _normalised_table(groups, criterion, checks)
        gaps = paper_gaps(records, criterion, checks)
        close = [p for p, g in gaps if g <= CLOSE]
        far = [p for p, g in gaps if g > CLOSE]
        lines += ["", f"The paper's learner comes within {CLOSE:.0%} (normalised) of the best "
                  f"decentralized value found on {len(close)} of {len(gaps)} problems"
                  + (f" ({', '.join(sorted(close))})" if close else "")
                  + (f"; not on {', '.join(sorted(far))}." if far else "."), ""]
        lines += [f"### Every row at `{criterion}`", ""] + _all_rows(records, criterion) + [""]
    lines += ["## Checks", ""]
    if failed:
        lines += ["| problem | criterion | check | method | detail |", "|---|---|---|---|---|"]
        lines += [f"| {c['problem']} | {c['criterion']} | {c['check']} | {c['method']} | "
                  f"{c['detail']} |" for c in failed]
    else:
        by_name: dict[str, int] = defaultdict(int)
        for c in checks:
            by_name[c["check"]] += 1
        lines += [f"- {name}: {n} passed" for name, n in by_name.items()]
    return "\n".join(lines) + "\n"


def write_figure(records: list[dict], path: Path) -> None:
    """Normalised scores of the learners and the best planner, per problem and criterion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    groups = group_rows(records)
    criteria = _criteria(records)
    fig, axes = plt.subplots(len(criteria), 1, figsize=(11, 3.6 * len(criteria)), squeeze=False)
    series = ("paper", "tuned", "robust", "factored", "init", "best planner")
    for ax, criterion in zip(axes[:, 0], criteria):
        problems = [p for (p, c), rows in groups.items() if c == criterion
                    and next(iter(rows.values()))["horizon"] is not None]
        x = np.arange(len(problems))
        width = 0.8 / len(series)
        for j, name in enumerate(series):
            ys = []
            for p in problems:
                rows = groups[(p, criterion)]
                if name == "best planner":
                    planners = [r for r in rows.values() if r.get("decentralized") and _ok(r)
                                and not r.get("sampled")]
                    r = max(planners, key=lambda r: r["value"]) if planners else None
                else:
                    r = rows.get(name)
                v = normalised(rows, r["value"]) if _ok(r) else None
                ys.append(np.nan if v is None else v)
            ax.bar(x + (j - len(series) / 2 + 0.5) * width, ys, width, label=name)
        ax.axhline(0, color="k", lw=0.5)
        ax.axhline(1, color="k", lw=0.5, ls="--")
        ax.set_xticks(x, problems, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("normalised score")
        ax.set_ylim(-0.6, 1.35)
        ax.set_title(f"criterion {criterion}: 0 = uniform random, 1 = centralized bound's "
                     "upper end (MMDP without one)", fontsize=9)
        ax.legend(fontsize=7, ncol=len(series), loc="upper center")
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def write_report(data: dict, markdown: Path, figure: Path, preamble: str = "") -> None:
    """Write ``markdown`` and ``figure`` from ``data`` (a records.json's content)."""
    from decpomdp._atomic import atomic_write_text

    write_figure(data["records"], figure)
    rel = Path("figures") / figure.name if figure.parent.name == "figures" else figure.name
    text = summary_markdown(data["records"], data["checks"], title=data["suite"],
                            figure=str(rel), preamble=preamble)
    atomic_write_text(markdown, text)


def headline(records: list[dict], checks: list[dict], criterion: str = "paper") -> str:
    """A short account for README: the cells, the checks, where the paper's learner comes
    within :data:`CLOSE` of the best decentralized value at ``criterion``, and the three
    largest gaps; then one line per problem."""
    groups = group_rows(records)
    problems = sorted({r["problem"] for r in records})
    ran = sum(r.get("status") == "ok" for r in records)
    skipped = sum(r.get("status") == "skipped" for r in records)
    errors = sum(r.get("status") == "error" for r in records)
    failed = [c for c in checks if not c["passed"]]
    gaps = paper_gaps(records, criterion, checks)
    close = sorted(p for p, g in gaps if g <= CLOSE)
    largest = ", ".join(f"{p} ({g:.2f})" for p, g in gaps[:3])
    lines = [
        f"{len(records)} records: {len(problems)} problems × {len(_criteria(records))} "
        f"criteria × {len(records) // max(1, len(groups))} methods ({ran} run, {skipped} "
        f"skipped with a reason, {errors} refused by the library with its message); "
        f"{len(checks) - len(failed)} of {len(checks)} checks passed.",
        "",
        f"At the `{criterion}` criterion the paper's learner comes within {CLOSE:.0%} "
        f"(normalised) of the best decentralized value found on {len(close)} of {len(gaps)} "
        f"problems ({', '.join(close) or 'none'}); the three largest gaps: {largest}.",
        "",
        "| problem | paper's learner | normalised | best decentralized found | bound "
        "[lower, upper] |",
        "|---|---|---|---|---|",
    ]
    for (problem, crit), rows in groups.items():
        if crit != criterion or next(iter(rows.values()))["horizon"] is None:
            continue
        paper, bound = rows.get("paper"), _family(rows, "bound")
        best = best_decentralized(rows, checks)
        lines.append(
            f"| {problem} | {fmt(paper['value'], paper.get('stderr')) if _ok(paper) else '–'} "
            f"| {fmt_score(normalised(rows, paper['value'])) if _ok(paper) else '–'} | "
            + (f"{fmt(best['value'])} ({best['method']})" if best else "–") + " | "
            + (f"[{fmt(bound['value'])}, {fmt(bound.get('upper'))}]" if bound else "–") + " |")
    return "\n".join(lines) + "\n"


def runs_preamble(folder: Path) -> str:
    """How a results folder's data were made, from its ``runs.json``: each run's command,
    cells, wall time, machine and commit ("" without the file)."""
    try:
        runs = json.loads((folder / "runs.json").read_text(encoding="utf-8"))["runs"]
    except (OSError, ValueError, KeyError):
        return ""
    lines = []
    for run in runs:
        p = run.get("provenance", {})
        machine = p.get("machine", {})
        lines.append(f"- `{p.get('command')}`: {run.get('ran')} cells run, "
                     f"{run.get('already_done')} already done, {run.get('seconds', 0):.0f} s "
                     f"wall on {machine.get('cores')} cores of {machine.get('cpu')} "
                     f"(decpomdp {p.get('version')}, commit {str(p.get('commit'))[:12]}, "
                     f"{p.get('date')})" + (f"; {run['note']}" if run.get("note") else ""))
    total = sum(float(r.get("seconds", 0)) for r in runs)
    return ("Made by these runs (wall time in all: "
            f"{total:.0f} s):\n\n" + "\n".join(lines))
