"""Numbers on a page that say which results folder they come from, checked against it.

A table on a page (``docs/reproduction.md``) declares its source with a marker on the line
before it, alone on its line::

    <!-- results: results/search-physics-seed0 -->

(the folder relative to the repository root; several folders, separated by spaces, for a table
of findings across seeds). Every number of such a table is then compared
with its recomputation from that folder (``results_folder.recompute``: from ``episodes.csv``
and the recorded seed), at the precision the page prints it: "+0.59" must be the recomputed
value rounded to two decimals, "5.2e-08" to two significant digits; "> 0.99" must hold as
stated; a dash ("–") states no number. Two kinds of table can be marked, told apart by their
first column:

- ``hypothesis`` (cells "H1 ..."): columns ``scenes``, ``mean paired difference [95 % BCa]``
  ("+0.59 [0.43, 0.78]"), ``d_z``, ``power``, ``Wilcoxon p (Holm)``, ``verdict``;
- ``method`` (the method's name as the pages write it): ``episodes``, ``scenes``,
  ``mean reward (95 % CI)`` ("1.07 [0.89, 1.26]"), ``sd``, ``decisions``, ``moves``,
  ``successes / failures``, ``occluders removed``, ``multi-lifts``, ``revealed objects grasped``,
  ``reveals``, ``filter misses``;
- ``contrast`` (cells "POMDP > pomcp": the greater method, then the other, as the pages or the
  registry name them): any paired contrast of the run, with the hypothesis columns (its verdict
  by the registered wording rule); for a run whose methods the registered hypotheses do not
  name, such as a peer's registered comparison;
- ``finding`` (cells "H1 ...", "registered subgroup interaction"), marked with one experiment's
  folders of several seeds: columns ``seed <S>`` (that seed's verdict) and ``replication`` (the
  registered replication rule's label, ``results_folder.replication_table``).

``render`` writes such tables from folders, so that a page's numbers are printed by the code that
checks them rather than copied by hand (``compare --markdown``).

A marked table with any other column is an error, never skipped: a marker promises that every
number of its table can be recomputed. Unmarked tables are not checked.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from objcomp_replay.reproduce.results_folder import Recomputation

MARKER = re.compile(r"^<!--\s*results:\s*(\S+(?:\s+\S+)*?)\s*-->$")
#: how the pages name the methods (the registry's names, and the tables' short forms)
METHOD_NAMES = {
    "best segmentation": "best-segmentation", "maximum utility": "max-utility",
    "pomdp": "pomdp", "pomdp+hallucination": "pomdp-hallucination",
    "pomdp with hallucination": "pomdp-hallucination", "pomdp+h": "pomdp-hallucination",
}
_NUMBER = re.compile(r"^([<>]\s*)?([+\-]?)(\d+(?:\.\d*)?|\.\d+)(?:e([+\-]?\d+))?$")


@dataclass
class MarkedTable:
    line: int  # 1-based line of the marker
    folder: str  # the first folder the marker names (the only one, except for finding tables)
    header: list[str]
    rows: list[list[str]]
    folders: list[str] = field(default_factory=list)  # every folder the marker names


@dataclass
class DocCheck:
    """The outcome of checking one page: how many numbers, and every problem found."""

    tables: list[MarkedTable] = field(default_factory=list)
    checked: int = 0
    problems: list[str] = field(default_factory=list)


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def marked_tables(text: str) -> list[MarkedTable]:
    """Every table preceded by a results marker (blank lines between them allowed)."""
    lines = text.splitlines()
    out = []
    i = 0
    while i < len(lines):
        m = MARKER.match(lines[i].strip())
        if not m:
            i += 1
            continue
        start, i = i, i + 1
        while i < len(lines) and not lines[i].strip():
            i += 1
        block = []
        while i < len(lines) and lines[i].lstrip().startswith("|"):
            block.append(lines[i])
            i += 1
        header = _cells(block[0]) if block else []
        rows = [_cells(b) for b in block[2:]]  # block[1] is the |---| separator
        folders = m.group(1).split()
        out.append(MarkedTable(line=start + 1, folder=folders[0], header=header, rows=rows,
                               folders=folders))
    return out


def _plain(cell: str) -> str:
    return cell.replace("**", "").replace("\u2212", "-").replace("\u2013", "-").strip()


def parse_number(text: str) -> tuple[str, float, float] | None:
    """(relation, value, half a unit of the last printed digit); None for a dash.

    ``relation`` is "=" for a printed value, ">" or "<" for a bound such as "> 0.99".
    """
    s = _plain(text).replace(" ", "")
    if s in ("-", ""):
        return None
    m = _NUMBER.match(s)
    if not m:
        raise ValueError(f"{text!r} is not a number")
    relation = (m.group(1) or "=").strip() or "="
    digits, exponent = m.group(3), int(m.group(4) or 0)
    decimals = len(digits.split(".")[1]) if "." in digits else 0
    value = float(f"{m.group(2)}{digits}e{exponent}")
    return relation, value, 0.5 * 10.0 ** (exponent - decimals)


def _matches(shown: tuple[str, float, float], value: float) -> bool:
    relation, v, half = shown
    if not math.isfinite(value):
        return False
    if relation == ">":
        return value > v
    if relation == "<":
        return value < v
    return abs(value - v) <= half * (1 + 1e-9) + 1e-12


def _interval(text: str) -> list[str]:
    """ "+0.59 [0.43, 0.78]" -> the three numbers as printed."""
    m = re.match(r"^(.*?)\[(.*?),(.*?)\]$", _plain(text))
    if not m:
        raise ValueError(f"{text!r} is not 'value [low, high]'")
    return [m.group(1), m.group(2), m.group(3)]


# per column: the fields of a recomputed row its printed numbers stand for (in order)
HYPOTHESIS_COLUMNS: dict[str, tuple[str, ...]] = {
    "scenes": ("scenes",), "mean paired difference [95 % BCa]": ("mean_diff", "ci_low", "ci_high"),
    "d_z": ("d_z",), "power": ("power",), "power (Holm level)": ("power_holm",),
    "Wilcoxon p (Holm)": ("p_holm",), "verdict": ("verdict",),
}
METHOD_COLUMNS: dict[str, tuple[str, ...]] = {
    "episodes": ("episodes",), "scenes": ("scenes",),
    "mean reward (95 % CI)": ("reward_mean", "reward_ci_low", "reward_ci_high"),
    "sd": ("reward_std",), "decisions": ("steps_mean",), "moves": ("moves_mean",),
    "successes / failures": ("successes_total", "failures_total"),
    "occluders removed": ("occluders_removed_total",), "multi-lifts": ("multi_lifts_total",),
    "revealed objects grasped": ("revealed_grasps_total",), "reveals": ("reveals_total",),
    "filter misses": ("filter_misses_total",),
}


def finding_columns(header: list[str]) -> dict[str, tuple[str, ...]]:
    """A finding table's columns: one verdict per ``seed <S>`` and the replication label."""
    return {c: (c,) for c in header[1:] if re.fullmatch(r"seed \d+", c) or c == "replication"}


def _split(column: str, cell: str, n: int) -> list[str]:
    if n == 1:
        return [cell]
    if "[" in cell:
        return _interval(cell)
    parts = [p for p in _plain(cell).split("/")]
    if len(parts) != n:
        raise ValueError(f"{column}: {cell!r} is not {n} numbers separated by '/'")
    return parts


def check_table(table: MarkedTable, lookup: Callable[[str], dict[str, Any] | None],
                report: DocCheck, where: str) -> None:
    """Every cell of one marked table against the recomputed row ``lookup(first cell)``."""
    kind = table.header[0] if table.header else ""
    columns = {"hypothesis": HYPOTHESIS_COLUMNS, "method": METHOD_COLUMNS,
               "contrast": HYPOTHESIS_COLUMNS, "finding": finding_columns(table.header)}.get(kind)
    if columns is None:
        report.problems.append(f"{where}: a marked table must start with a 'hypothesis', "
                               f"'method', 'contrast' or 'finding' column, not {kind!r}")
        return
    unknown = [c for c in table.header[1:] if c not in columns]
    if unknown:
        report.problems.append(f"{where}: no recomputation for column(s) {unknown} (a marked "
                               f"table may hold only {sorted(columns)})")
        return
    if not table.rows:
        report.problems.append(f"{where}: the marker is followed by no table rows")
    for cells in table.rows:
        name = _plain(cells[0])
        row = lookup(name)
        if row is None:
            report.problems.append(f"{where}: {name!r} is not in the recomputation")
            continue
        for column, cell in zip(table.header[1:], cells[1:]):
            fields = columns[column]
            try:
                printed = _split(column, cell, len(fields))
                for fname, text in zip(fields, printed):
                    value = row.get(fname, float("nan"))
                    report.checked += 1
                    if isinstance(value, str):  # a verdict or a replication label
                        if _plain(text) != str(value):
                            report.problems.append(f"{where}: {name} {column}: page says "
                                                   f"{_plain(text)!r}, recomputed {value!r}")
                        continue
                    shown = parse_number(text)
                    if shown is not None and not _matches(shown, float(value)):
                        report.problems.append(f"{where}: {name} {column}: page says "
                                               f"{text.strip()}, recomputed {float(value):.6g}")
            except (ValueError, TypeError) as exc:
                report.problems.append(f"{where}: {name} {column}: {exc}")


def _method_rows(rec: Recomputation) -> dict[str, dict[str, Any]]:
    """Per method (registry name, in the summary's order): its reward summary and its counts."""
    counts = {str(r["method"]): r for r in rec.counts.to_dict(orient="records")}
    return {str(r["method"]): {**counts.get(str(r["method"]), {}), **r}
            for r in rec.summary.to_dict(orient="records")}


def _contrast_rows(rec: Recomputation) -> dict[tuple[str, str], dict[str, Any]]:
    """Per (greater, less) contrast of the run: its row with its verdict by the wording rule."""
    return {(str(r["greater"]), str(r["less"])): {**r, "verdict": _verdict(r)}
            for r in rec.contrasts.to_dict(orient="records")}


def _lookups(rec: Recomputation) -> dict[str, Callable[[str], dict[str, Any] | None]]:
    """Row finders of one folder's recomputation, by the first column's kind."""
    hyps = {str(r["hypothesis"]): r for r in rec.verdicts.to_dict(orient="records")}
    methods = _method_rows(rec)
    contrasts = _contrast_rows(rec)

    def hypothesis(name: str) -> dict[str, Any] | None:
        return hyps.get(name.split()[0]) if name else None

    def method(name: str) -> dict[str, Any] | None:
        return methods.get(METHOD_NAMES.get(name.lower(), name))

    def contrast(name: str) -> dict[str, Any] | None:
        greater, _, less = (part.strip() for part in name.partition(">"))
        key = (METHOD_NAMES.get(greater.lower(), greater), METHOD_NAMES.get(less.lower(), less))
        return contrasts.get(key)

    return {"hypothesis": hypothesis, "method": method, "contrast": contrast}


def _verdict(contrast: dict[str, Any]) -> str:
    """A contrast's verdict by the registered wording rule (``analyzers.verdicts``)."""
    from analyzers.verdicts import verdict

    return verdict(float(contrast["p_holm"]), float(contrast["ci_high"]), int(contrast["scenes"]))


def _finding_lookup(recs: list[Recomputation]) -> Callable[[str], dict[str, Any] | None]:
    """Finder of a finding's row of the replication table of several seeds' folders."""
    from objcomp_replay.reproduce.results_folder import replication_table

    rows = {str(r["finding"]): r for r in replication_table(recs).to_dict(orient="records")}
    by_key = {name.split()[0]: r for name, r in rows.items() if re.fullmatch(r"H\d+", name.split()[0])}

    def finding(name: str) -> dict[str, Any] | None:
        return rows.get(name) or (by_key.get(name.split()[0]) if name else None)

    return finding


def check_document(path: Path, root: Path) -> DocCheck:
    """Every marked table of the page at ``path`` against its folders (relative to ``root``);
    a folder whose own results.json disagrees with its table is a problem too (the page would
    copy numbers nobody can recompute)."""
    from objcomp_replay.errors import InputError
    from objcomp_replay.reproduce.results_folder import recompute

    report = DocCheck(tables=marked_tables(Path(path).read_text()))
    recs: dict[str, Recomputation | None] = {}
    for table in report.tables:
        where = f"{Path(path).name}:{table.line} ({' '.join(table.folders)})"
        for name in table.folders:
            if name in recs:
                continue
            try:
                recs[name] = recompute(Path(root) / name)
                report.problems += [f"{where}: the folder itself: {m}"
                                    for m in recs[name].mismatches]  # type: ignore[union-attr]
            except InputError as exc:
                report.problems.append(f"{where}: {exc}")
                recs[name] = None
        found = [recs[n] for n in table.folders]
        if any(r is None for r in found):
            continue
        kind = table.header[0] if table.header else ""
        try:
            if kind == "finding":
                lookup = _finding_lookup([r for r in found if r is not None])
            elif len(found) != 1:
                report.problems.append(f"{where}: a {kind!r} table names one folder, not "
                                       f"{len(found)}")
                continue
            else:
                lookup = _lookups(found[0]).get(kind, lambda _n: None)  # type: ignore[arg-type]
        except InputError as exc:
            report.problems.append(f"{where}: {exc}")
            continue
        check_table(table, lookup, report, where)
    return report


# ------------------------------------------------------------------------------ rendering

#: how the pages write the built-in methods' names (a plugin's registry name is written as is)
PAGE_NAMES = {"best-segmentation": "Best segmentation", "max-utility": "Maximum utility",
              "pomdp": "POMDP", "pomdp-hallucination": "POMDP+hallucination"}
#: the method table's count columns, in page order, each shown where the run counts it
_COUNT_COLUMNS = ("occluders removed", "multi-lifts", "revealed objects grasped", "reveals",
                  "filter misses")
MINUS = "\u2212"


def _signed(x: float, plus: bool = False) -> str:
    """Two decimals (three where two would print a nonzero value as 0.00), the page's minus; a
    dash for a number the run could not give (NaN: e.g. d_z of identical rewards)."""
    if not math.isfinite(x):
        return "\u2013"
    text = f"{x:+.2f}" if plus else f"{x:.2f}"
    if x != 0 and abs(x) < 0.005:
        text = f"{x:+.3f}" if plus else f"{x:.3f}"
    return text.replace("-", MINUS)


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "\u2013"
    if p < 1e-3:
        return f"{p:.1e}"
    return f"{p:.2g}" if p < 0.1 else f"{p:.2f}"


def _power(power: float, effect: float) -> str:
    if not (math.isfinite(power) and math.isfinite(effect)) or effect <= 0:
        return "\u2013"  # no power for an effect in the other direction
    return "> 0.99" if power > 0.99 else f"{power:.2f}"


def _marked(folders: list[str], header: list[str], rows: list[list[str]]) -> list[str]:
    return [f"<!-- results: {' '.join(folders)} -->", "| " + " | ".join(header) + " |",
            "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def _effect_cells(v: dict[str, Any]) -> list[str]:
    """The hypothesis columns of one contrast's row, as the pages print them."""
    return [str(int(v["scenes"])),
            f"{_signed(float(v['mean_diff']), plus=True)} "
            f"[{_signed(float(v['ci_low']))}, {_signed(float(v['ci_high']))}]",
            _signed(float(v["d_z"])), _power(float(v["power"]), float(v["mean_diff"])),
            _power(float(v["power_holm"]), float(v["mean_diff"])), _p(float(v["p_holm"])),
            f"**{v['verdict']}**"]


def render_folder(rec: Recomputation, name: str) -> list[str]:
    """The method and hypothesis tables of one results folder, marked with ``name``."""
    methods = _method_rows(rec)
    best = max((float(r["reward_mean"]) for r in methods.values()), default=float("nan"))
    counts = {c for c in _COUNT_COLUMNS if METHOD_COLUMNS[c][0] in rec.counts.columns}
    header = ["method", "episodes", "mean reward (95 % CI)", "sd", "decisions", "moves",
              "successes / failures"] + [c for c in _COUNT_COLUMNS if c in counts]
    rows = []
    for method, row in methods.items():
        mean = f"{float(row['reward_mean']):.2f}"
        rows.append([PAGE_NAMES.get(method, method), str(row["episodes"]),
                     (f"**{mean}**" if float(row["reward_mean"]) == best and len(methods) > 1
                      else mean) + f" [{_signed(float(row['reward_ci_low']))}, "
                                   f"{_signed(float(row['reward_ci_high']))}]",
                     f"{float(row['reward_std']):.2f}", f"{float(row['steps_mean']):.2f}",
                     f"{float(row['moves_mean']):.2f}",
                     f"{int(row['successes_total'])} / {int(row['failures_total'])}"]
                    + [str(int(row[METHOD_COLUMNS[c][0]])) for c in _COUNT_COLUMNS if c in counts])
    lines = _marked([name], header, rows)
    hyp_rows = []
    for v in rec.verdicts.to_dict(orient="records"):
        if not v.get("scenes"):
            continue  # a hypothesis whose methods this run did not hold
        hyp_rows.append([f"{v['hypothesis']} {v['finding']}", *_effect_cells(v)])
    columns = ["scenes", "mean paired difference [95 % BCa]", "d_z", "power", "power (Holm level)",
               "Wilcoxon p (Holm)", "verdict"]
    if hyp_rows:
        lines += [""] + _marked([name], ["hypothesis", *columns], hyp_rows)
    elif not rec.contrasts.empty:  # methods no registered hypothesis names: every contrast
        rows = [[f"{PAGE_NAMES.get(g, g)} > {PAGE_NAMES.get(le, le)}", *_effect_cells(v)]
                for (g, le), v in _contrast_rows(rec).items()]
        lines += [""] + _marked([name], ["contrast", *columns], rows)
    if rec.interaction:
        from objcomp_replay.reproduce.results_folder import interaction_verdict

        i = rec.interaction
        lines += ["", f"Registered subgroup ({i.get('subgroup', 'subgroup')}): "
                      f"{PAGE_NAMES.get(str(i.get('greater')), i.get('greater'))} \u2212 "
                      f"{PAGE_NAMES.get(str(i.get('less')), i.get('less'))} per scene {_signed(float(i.get('mean_in', 'nan')), True)} "
                      f"inside ({i.get('n_in')} scenes), "
                      f"{_signed(float(i.get('mean_out', 'nan')), True)} outside ({i.get('n_out')}); "
                      f"one-sided permutation p = {_p(float(i.get('p_value', float('nan'))))}: "
                      f"**{interaction_verdict(i)}** (a sentence: the page test does not check it)."]
    return lines


def render(root: Path, names: list[str], recs: list[Recomputation] | None = None) -> str:
    """Marked markdown tables of results folders (``names`` relative to ``root``): each folder's
    method and hypothesis tables and, for several seeds of one experiment, their findings side
    by side with the replication label. What ``check_document`` checks, printed by the code
    (``recs``: the folders' recomputations where the caller has them)."""
    from objcomp_replay.reproduce.results_folder import recompute, replication_table

    if recs is None:
        recs = [recompute(Path(root) / n) for n in names]
    lines: list[str] = []
    for rec, name in zip(recs, names):
        lines += [f"`{name}` (seed {rec.seed}):", ""] + render_folder(rec, name) + [""]
    if len(recs) > 1:
        table = replication_table(recs)
        seeds = [c for c in table.columns if c.startswith("seed ")]
        lines += _marked(names, ["finding", *seeds, "replication"],
                         [[str(r["finding"]), *[f"**{r[s]}**" for s in seeds],
                           f"**{r['replication']}**"] for r in table.to_dict(orient="records")])
    return "\n".join(lines) + "\n"
