"""The Markdown summary of a report: the tables of report.json, for people and for docs/results.md."""

from __future__ import annotations

from pathlib import Path


def markdown(report: dict) -> str:
    lines = _score_table(report) + _comparison_table(report) + _learning_lines(report) + _strategy_table(report)
    lines += ["", "Figures:", ""] + [f"- `{name}`: {path}" for name, path in report["figures"].items()]
    return "\n".join(lines) + "\n"


def _cell(entry: dict) -> str:
    return f"{entry['mean']:.3f} [{entry['ci95'][0]:.3f}, {entry['ci95'][1]:.3f}]"


def _score_table(report: dict) -> list[str]:
    score = report["score"]
    unfinished = {
        agent: [s for s in statuses if s != "complete"] for agent, statuses in report.get("run_status", {}).items()
    }
    lines = [
        f"# Results: {Path(report['results']).name}",
        "",
        *(
            f"**{agent}: {len(bad)} run(s) not complete ({', '.join(sorted(set(bad)))}); their rows so far count.**"
            for agent, bad in unfinished.items()
            if bad
        ),
        f"Active phase only; CIs are 95 % t-intervals over seeds; `_final` = last {report['final_steps']} "
        f"active steps.",
        "",
        f"| agent | seeds | {score} | {score} final | J_H (nats) | J_H final | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for agent, table in report["agents"].items():
        lines.append(
            f"| {agent} | {report['seeds'][agent]} | {_cell(table[score])} | {_cell(table[score + '_final'])} "
            f"| {_cell(table['J_H'])} | {_cell(table['J_H_final'])} | {report['wall_seconds'][agent]:.0f} |"
        )
    return lines


def _comparison_table(report: dict) -> list[str]:
    if not report["comparisons"]:
        return []
    score = report["score"]
    test = next(iter(next(iter(report["comparisons"].values())).values()))["test"]
    lines = [
        "",
        f"AIF against the others (mean of AIF / mean of the other - 1; {test}-test p-value):",
        "",
        f"| other | {score} | {score} final | J_H | J_H final |",
        "| --- | --- | --- | --- | --- |",
    ]
    for other, values in report["comparisons"].items():
        row = [
            f"{values[k]['aif_over_other_minus_1']:+.1%} (p={values[k]['p']:.2g})"
            for k in ("score", "score_final", "J_H", "J_H_final")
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
