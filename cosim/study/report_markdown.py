"""The Markdown summary of a report: the tables of report.json, for people and for docs/results.md."""

from __future__ import annotations

from pathlib import Path


def markdown(report: dict) -> str:
    lines = _score_table(report) + _comparison_table(report) + _learning_lines(report) + _strategy_table(report)
    lines += ["", "Figures:", ""] + [f"- `{name}`: {path}" for name, path in report["figures"].items()]
    if report.get("skipped"):
        lines += ["", "Not in this report (the step logs do not hold what it needs):", ""]
        lines += [f"- {line}" for line in report["skipped"]]
    return "\n".join(lines) + "\n"


def _cell(entry: dict | None) -> str:
    if entry is None:
        return "n/a"
    # three decimals for the scores; E(U) is in the sensors' units squared, often far below 1e-3
    spec = ".3f" if 1e-2 <= abs(entry["mean"]) < 1e4 else ".3g"
    return f"{entry['mean']:{spec}} [{entry['ci95'][0]:{spec}}, {entry['ci95'][1]:{spec}}]"


def _columns(report: dict) -> list[str]:
    """The metrics some agent has, in the order score, J_H, objective, each then its ``_final``."""
    present = {name for table in report["agents"].values() for name in table}
    names = [report["score"], "J_H", report.get("objective", "")]
    return [column for name in names for column in (name, f"{name}_final") if column in present]


def _score_table(report: dict) -> list[str]:
    unfinished = {
        agent: [s for s in statuses if s != "complete"] for agent, statuses in report.get("run_status", {}).items()
    }
    columns = _columns(report)
    lines = [
        f"# Results: {Path(report['results']).name}",
        "",
        *(
            f"**{agent}: {len(bad)} run(s) not complete ({', '.join(sorted(set(bad)))}); their rows so far count.**"
            for agent, bad in unfinished.items()
            if bad
        ),
        f"Active phase only; CIs are 95 % t-intervals over the n seeds (the `seeds` column), cut to what "
        f"the metric can take; {_final_note(report)}; n/a: the agent's step log does not hold what the metric needs.",
        "",
        "| agent | seeds | " + " | ".join(_final_header(report, c) for c in columns) + " | wall s |",
        "| --- | --- | " + " | ".join("---" for _ in columns) + " | --- |",
    ]
    for agent, table in report["agents"].items():
        cells = " | ".join(_cell(table.get(column)) for column in columns)
        lines.append(f"| {agent} | {report['seeds'][agent]} | {cells} | {report['wall_seconds'][agent]:.0f} |")
    return lines


def _final_spans(report: dict) -> dict[str, int]:
    """The active steps each agent's ``_final`` scores average (older reports: the steps asked for)."""
    return report.get("final_span") or dict.fromkeys(report["agents"], report["final_steps"])


def _final_note(report: dict) -> str:
    spans, asked = _final_spans(report), report["final_steps"]
    if len(set(spans.values())) == 1:
        span = next(iter(spans.values()))
        whole = f" (the whole active phase, which has {span} < {asked})" if span < asked else ""
        return f"`_final` = the last {span} active steps{whole}"
    listed = ", ".join(f"{agent} {span}" for agent, span in spans.items())
    return f"`_final` = the last {asked} active steps, or the whole active phase where shorter: {listed}"


def _final_header(report: dict, column: str) -> str:
    """``J_E_final (last 50)``: every table says how long its final phase is."""
    if not column.endswith("_final"):
        return column
    spans = set(_final_spans(report).values())
    return f"{column} (last {spans.pop()})" if len(spans) == 1 else f"{column} (see note)"


def _comparison_table(report: dict) -> list[str]:
    if not report["comparisons"]:
        return []
    every = ("score", "score_final", "J_H", "J_H_final", "objective", "objective_final")
    keys = [k for k in every if any(k in values for values in report["comparisons"].values())]
    if not keys:
        return []
    test = next(v for values in report["comparisons"].values() for v in values.values())["test"]
    header = [
        _final_header(report, k.replace("score", report["score"]).replace("objective", report.get("objective", "")))
        for k in keys
    ]
    lines = [
        "",
        f"AIF against the others (mean of AIF / mean of the other - 1; {test}-test p-value):",
        "",
        "| other | " + " | ".join(header) + " |",
        "| --- | " + " | ".join("---" for _ in keys) + " |",
    ]
    for other, values in report["comparisons"].items():
        row = [
            f"{values[k]['aif_over_other_minus_1']:+.1%} (p={values[k]['p']:.2g})" if k in values else "n/a"
            for k in keys
        ]
        lines.append(f"| {other} | " + " | ".join(row) + " |")
    return lines


def _learning_lines(report: dict) -> list[str]:
    lines = []
    if report.get("a_entropy_first_last"):
        lines += ["", "Normalised A entropy, first -> last active step (seed mean):", ""]
        for agent, modalities in report["a_entropy_first_last"].items():
            text = ", ".join(f"{m} {v[0]:.3f} -> {v[1]:.3f}" for m, v in modalities.items())
            if text:
                lines.append(f"- {agent}: {text}")
    if report.get("cluster_purity"):
        text = ", ".join(f"{a} {p:.2f}" for a, p in report["cluster_purity"].items())
        lines += [
            "",
            f"Reservoir-cluster purity w.r.t. the true context (median over seeds; 1 = every cluster "
            f"holds one context): {text}",
        ]
    return lines


def _strategy_table(report: dict) -> list[str]:
    if not report.get("strategies"):
        return []
    lines = [
        "",
        "Settled strategies (last quarter of the active phase), per true context:",
        "",
        "| agent | context | mean values | most frequent (share) |",
        "| --- | --- | --- | --- |",
    ]
    for agent, contexts in report["strategies"].items():
        for context, s in contexts.items():
            mean = ", ".join(f"{k}={v:.2f}" for k, v in s["mean"].items())
            best = ", ".join(f"{k}={v:g}" for k, v in s["most_frequent"].items())
            lines.append(f"| {agent} | {context} | {mean} | {best} ({s['most_frequent_share']:.0%}) |")
    return lines
