"""docs/RESULTS.md from a benchmark's results: every number of ours comes from
results.json, the paper's from ``PAPER`` (each with where the paper states it)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from uvg_ros.benchmark.settings import BenchmarkSettings
from uvg_ros.report.benchmark_figures import (
    FAMILIES,
    common_speed,
    families,
    family,
    ok_rows,
    write_figures,
)

#: The paper's figures (uvg_paper.txt), quoted with where they are stated.
PAPER: dict[str, Any] = {
    "uvg_band_mps": (0.23, 0.42),          # section IV.B, Fig. 8
    "sweep_mps": (0.1, 0.5),               # section IV, first paragraph
    "common_speed_mps": 0.30,              # eq. 26
    "cot_uvg": 0.017,                      # eq. 26
    "cot_topt_nmpc": 0.025,                # eq. 26
    "uvg_advantage": 0.32,                 # after eq. 26: "32% more efficient"
    "uvg_wins_mps": (0.27, 0.42),          # section V, Fig. 10
    "uvg_cot_minimum_mps": 0.28,           # section IV.B, Fig. 10
}

FIGURES = [("fig10_cot.png", "Fig. 10: cost of transport against speed"),
           ("fig8_torso.png", "Fig. 8: torso angle, mean and range"),
           ("fig9_torques.png", "Fig. 9: joint torques, mean and range"),
           ("fig6_phase_planes.png", "Fig. 6: phase planes at the common speed"),
           ("fig7_power.png", "Fig. 7: motor power at the common speed"),
           ("update_cost.png", "Cost of one controller update")]


def _f(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}f}"


def _span(values, digits=3, unit="") -> str:
    if not values:
        return "none"
    return f"{min(values):.{digits}f} .. {max(values):.{digits}f}{unit}"


def uvg_wins(results: dict, objective: str = "effort") -> list[float]:
    """UVG speeds (m/s) at which UVG's COT is below TOPT(``objective``)+NMPC's (linearly
    interpolated between tracked speeds; only inside the tracked range)."""
    nmpc = ok_rows(results, "topt_nmpc", objective)
    if len(nmpc) < 2:
        return []
    v = np.array([r["speed_mps"] for r in nmpc])
    cot = np.array([r["cot_nmpc"] for r in nmpc])
    wins = []
    for row in ok_rows(results, "uvg"):
        s = row["speed_mps"]
        if v[0] <= s <= v[-1] and row["cot"] < float(np.interp(s, v, cot)):
            wins.append(s)
    return wins


#: The four figures UVG is compared with, per family: (row key, what it is).
AGAINST = (("cot_topt", "open loop, eq. 25"), ("cot_nmpc", "closed loop, eq. 25"),
           ("cot_net_topt", "open loop, net work"), ("cot_net_nmpc", "closed loop, net work"))


def paired(results: dict, objective: str) -> list[tuple[dict, dict]]:
    """(UVG row, TOPT(``objective``)+NMPC row) at every UVG speed both walked (TOPT
    solved at UVG's step's own speed), by speed."""
    nmpc = {round(r["speed_mps"], 9): r for r in ok_rows(results, "topt_nmpc", objective)}
    out = []
    for u in ok_rows(results, "uvg"):
        row = nmpc.get(round(u.get("seed_speed_mps", u["speed_mps"]), 9))
        if row is not None:
            out.append((u, row))
    return out


def saving(uvg: float | None, other: float | None) -> float | None:
    """UVG's saving against ``other`` (1 - uvg / other; negative: UVG spends more)."""
    if uvg is None or other is None or not other > 0:
        return None
    return 1 - uvg / other


def family_comparison(results: dict, objective: str) -> dict:
    """UVG against one TOPT family: at the common speed and over the UVG speeds both
    walked, in eq. 25 and in net work, open loop (TOPT's plan) and closed loop (NMPC)."""
    nmpc = ok_rows(results, "topt_nmpc", objective)
    rows = [r for r in results["topt_nmpc"] if family(r) == objective]
    pairs = paired(results, objective)
    out: dict = {"nmpc_speeds": [r["speed_mps"] for r in nmpc], "rows": len(rows),
                 "uvg_wins": uvg_wins(results, objective), "pairs": len(pairs)}
    band = {}
    for key, _ in AGAINST:
        uvg_key = "cot_net" if "net" in key else "cot"
        values = [x for u, n in pairs
                  if (x := saving(u.get(uvg_key), n.get(key))) is not None]
        band[key] = {"savings": values, "wins": sum(x > 0 for x in values)}
    out["band"] = band
    pair = common_speed(results, PAPER["common_speed_mps"], objective)
    if pair is not None:
        u, n = pair
        out["common"] = {"speed": u["speed_mps"], "cot_uvg": u["cot"],
                         "cot_net_uvg": u.get("cot_net"),
                         **{key: n.get(key) for key, _ in AGAINST},
                         "min_clearance_uvg_m": u.get("min_clearance_m"),
                         "min_clearance_nmpc_m": n.get("min_clearance_m")}
    out["nmpc_topt_ratio"] = [r["cot_nmpc"] / r["cot_topt"] for r in nmpc
                              if r.get("cot_topt")]
    # the optimality self-check at UVG speeds, in the family's own objective
    if objective == "effort":
        out["self_check"] = [r["cost"] / r["cost_uvg"] for r in rows
                             if r.get("cost_uvg") and r.get("cost") is not None]
    else:
        out["self_check"] = [r["cot_topt"] / r["cot_uvg_step"] for r in rows
                             if r.get("cot_uvg_step") and r.get("cot_topt") is not None]
    out["nmpc_update_ms"] = [r["update_ms"] for r in nmpc if r.get("update_ms") is not None]
    return out


def comparison(results: dict) -> dict:
    """The figures the report compares: UVG's, and each TOPT family's against it."""
    uvg = ok_rows(results, "uvg")
    return {"uvg_speeds": [r["speed_mps"] for r in uvg],
            "uvg_theory_ratio": [r["cot"] / r["cot_theory"] for r in uvg
                                 if r.get("cot_theory")],
            "uvg_clearance_m": [r["min_clearance_m"] for r in uvg
                                if r.get("min_clearance_m") is not None],
            "uvg_update_us": [r["update_us"] for r in uvg if r.get("update_us") is not None],
            "families": {o: family_comparison(results, o) for o in families(results)}}


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:+.0f} %"


def _pct_span(values) -> str:
    if not values:
        return "none"
    return f"{100 * min(values):+.0f} .. {100 * max(values):+.0f} %"


def _label(objective: str) -> str:
    return {"effort": "TOPT(effort)", "cot": "TOPT(COT)"}.get(objective, objective)


def _what_was_run(results: dict) -> list[str]:
    s = results["settings"]
    lo, hi = results["scan"]["stable_range_deg"]
    cmd = (f"uvg-ros benchmark --params {results.get('params', '<design.yaml>')} --out DIR "
           f"--a-star-step {s['a_star_step_deg']:g} --scan-from {s['scan_from_deg']:g} "
           f"--scan-to {s['scan_to_deg']:g} --speeds {s['speeds']} "
           f"--speed-margin {s['speed_margin']:g} --steps {s['steps']} "
           f"--settle-steps {s['settle_steps']} "
           f"--passes {','.join(map(str, s['topt_passes']))} "
           f"--objectives {','.join(s.get('objectives', ['effort']))} "
           f"--clearance {s.get('clearance_m', 'n/a')}")
    if s.get("topt_max_iter", BenchmarkSettings.topt_max_iter) != BenchmarkSettings.topt_max_iter:
        cmd += f" --topt-max-iter {s['topt_max_iter']}"
    if not s.get("topt_schedule_search", True):
        cmd += " --no-schedule-search"
    if s.get("nmpc_economic_weight"):
        cmd += f" --nmpc-economic {s['nmpc_economic_weight']:g}"
    if s.get("nmpc_torque_weight", BenchmarkSettings.nmpc_torque_weight) != \
            BenchmarkSettings.nmpc_torque_weight:
        cmd += f" --nmpc-torque-weight {s['nmpc_torque_weight']:g}"
    versions = ", ".join(f"{k} {v}" for k, v in results["versions"].items())
    defaults = BenchmarkSettings().to_dict()
    changed = [f"{k} {s[k]} (default {defaults[k]})" for k in defaults
               if k in s and s[k] != defaults[k]]
    counts = ", ".join(f"{len([r for r in results['topt_nmpc'] if family(r) == o])} "
                       f"speeds of {_label(o)}" for o in families(results)) \
        or "no TOPT+NMPC point"
    return [f"- Design `{results['design']['name']}` (fingerprint "
            f"`{results['design']['fingerprint_sha256'][:12]}`): `{cmd}`",
            f"- Stable passive range found by the scan of "
            f"{s['scan_from_deg']:g} .. {s['scan_to_deg']:g} deg: "
            f"{lo:.3f} .. {hi:.3f} deg; {len(results['uvg'])} values of a*; {counts}.",
            f"- Every walk discards {s['settle_steps']} steps and measures the next "
            f"{s['steps']} (COT eq. 25, absolute motor power; net-work COT beside it).",
            f"- Every TOPT plan keeps the swing foot above a floor peaking at "
            f"{1000 * s.get('clearance_m', math.nan):g} mm mid-step (the sine floor of "
            "`metrics.clearance`, which every gait's `min_clearance_m` measures).",
            f"- Wall time {results['wall_time_s']:.0f} s; {versions}.",
            ("- **Not the default sweep**: " + "; ".join(changed) + "."
             if changed else "- The default sweep."),
            *([f"- **Partial**: the sweep stopped before the end (not run: "
               f"{results.get('pending', 'unknown')}); every figure below is of the "
               "points it finished."] if results.get("complete") is False else []), ""]


def _paper_table(c: dict, results: dict) -> list[str]:
    p = PAPER
    lines = ["| | paper | ours |", "| --- | --- | --- |",
             f"| UVG walks at | {p['uvg_band_mps'][0]} .. {p['uvg_band_mps'][1]} m/s | "
             f"{_span(c['uvg_speeds'], unit=' m/s')} ({len(c['uvg_speeds'])} of "
             f"{len(results['uvg'])} a*) |"]
    for o, f in c["families"].items():
        lines.append(f"| {_label(o)}+NMPC walks at | the whole sweep ({p['sweep_mps'][0]} "
                     f".. {p['sweep_mps'][1]} m/s) | {_span(f['nmpc_speeds'], unit=' m/s')} "
                     f"({len(f['nmpc_speeds'])} of {f['rows']} speeds) |")
    for o, f in c["families"].items():
        common = f.get("common")
        if not common:
            lines.append(f"| COT at a common speed (eq. 26), {_label(o)} | UVG "
                         f"{p['cot_uvg']}, TOPT+NMPC {p['cot_topt_nmpc']} | no speed walked "
                         "by both |")
            continue
        lines.append(f"| COT at a common speed (eq. 26), {_label(o)} | UVG {p['cot_uvg']}, "
                     f"TOPT+NMPC {p['cot_topt_nmpc']} at {p['common_speed_mps']} m/s | UVG "
                     f"{_f(common['cot_uvg'], 4)}, TOPT {_f(common['cot_topt'], 4)} open "
                     f"loop, +NMPC {_f(common['cot_nmpc'], 4)} at {_f(common['speed'])} m/s |")
        lines.append(f"| UVG's saving there against {_label(o)}+NMPC (closed loop) | "
                     f"{100 * p['uvg_advantage']:.0f} % | "
                     f"{_pct(saving(common['cot_uvg'], common['cot_nmpc']))} |")
    lines.append(f"| UVG COT / sin\\|a*\\| | close to 1 for most of V* | "
                 f"{_span(c['uvg_theory_ratio'])} |")
    lines.append(f"| UVG's swing-foot clearance (sine floor) | not reported | "
                 f"{_span([1000 * x for x in c['uvg_clearance_m']], 2, ' mm')} |")
    for o, f in c["families"].items():
        what = ("J / J of UVG's step" if o == "effort"
                else "open-loop COT / COT of UVG's step")
        lines.append(f"| {_label(o)}'s self-check: {what} (at UVG speeds; <= 1 + 2 %) | "
                     f"not reported | {_span(f['self_check'], 3)} |")
        lines.append(f"| {_label(o)}+NMPC COT / its open-loop COT | above 1, growing | "
                     f"{_span(f['nmpc_topt_ratio'], 2)} |")
    updates = [(o, f["nmpc_update_ms"]) for o, f in c["families"].items() if f["nmpc_update_ms"]]
    if c["uvg_update_us"] and updates:
        uvg_us = float(np.median(c["uvg_update_us"]))
        nmpc = ", ".join(f"NMPC on {_label(o)} {float(np.median(ms)):.2f} ms"
                         for o, ms in updates)
        lines.append(f"| cost of one update (median) | UVG O(n), NMPC O(i p n^3) | UVG "
                     f"{uvg_us:.1f} us, {nmpc} |")
    return lines


def _claim(c: dict) -> list[str]:
    """UVG against each family, at the common speed and over the band, and what the
    claim "UVG beats numerical optimisation" means here; read off the numbers."""
    lines = ["UVG's saving in cost of transport, 1 - COT(UVG) / COT(other) (negative: UVG "
             "spends more), at the common speed and over the UVG speeds both walked:", "",
             "| against | at the common speed | over the band | UVG cheaper at |",
             "| --- | --- | --- | --- |"]
    for o, f in c["families"].items():
        common = f.get("common") or {}
        for key, what in AGAINST:
            uvg_key = "cot_net_uvg" if "net" in key else "cot_uvg"
            band = f["band"][key]
            lines.append(f"| {_label(o)}, {what} | "
                         f"{_pct(saving(common.get(uvg_key), common.get(key)))} | "
                         f"{_pct_span(band['savings'])} | {band['wins']} of {f['pairs']} "
                         "speeds |")
    lines += ["", f"The paper: UVG {100 * PAPER['uvg_advantage']:.0f} % cheaper than "
              f"TOPT+NMPC at {PAPER['common_speed_mps']} m/s (eq. 26), in eq. 25 closed "
              "loop, against a TOPT that minimises the squared torques (eq. 16).", ""]
    lines += [f"- {sentence}" for sentence in _verdicts(c)]
    return lines


def _verdicts(c: dict) -> list[str]:
    out = []
    for o, f in c["families"].items():
        for key, what in AGAINST:
            band = f["band"][key]
            if not band["savings"]:
                continue
            if band["wins"] == len(band["savings"]):
                verdict = "beats it at every speed both walked"
            elif band["wins"] == 0:
                verdict = "loses to it at every speed both walked"
            else:
                verdict = (f"beats it at {band['wins']} of {len(band['savings'])} speeds "
                           "and loses at the others")
            out.append(f"Against {_label(o)} ({what}) UVG {verdict} "
                       f"({_pct_span(band['savings'])}).")
    out += _meaning(c)
    return out


def _meaning(c: dict) -> list[str]:
    """What "UVG beats numerical optimisation" means after the comparison: against the
    optimiser of the metric compared, closed loop, beside the paper's figure."""
    strongest = "cot" if "cot" in c["families"] else next(iter(c["families"]), None)
    if strongest is None:
        return []
    f = c["families"][strongest]
    common = f.get("common") or {}
    closed = saving(common.get("cot_uvg"), common.get("cot_nmpc"))
    open_loop = saving(common.get("cot_uvg"), common.get("cot_topt"))
    band = f["band"]["cot_nmpc"]
    where = (f"at {_f(common.get('speed'))} m/s" if common else "at no common speed")
    said = [f'"UVG beats numerical optimisation", read against {_label(strongest)}'
            + (" (the optimiser of eq. 25 itself, the metric compared)"
               if strongest == "cot" else "") +
            f": {where} UVG's saving is {_pct(closed)} against its closed loop and "
            f"{_pct(open_loop)} against its open-loop plan (negative: UVG spends more; "
            "the paper: "
            f"{100 * PAPER['uvg_advantage']:.0f} % against TOPT(effort)+NMPC at "
            f"{PAPER['common_speed_mps']} m/s); over the band UVG is cheaper than its "
            f"closed loop at {band['wins']} of {f['pairs']} UVG speeds."]
    if strongest == "cot" and "effort" in c["families"]:
        effort = c["families"]["effort"].get("common") or {}
        said.append(f"Against TOPT(effort)+NMPC, an optimiser of another objective, the "
                    f"saving there is "
                    f"{_pct(saving(effort.get('cot_uvg'), effort.get('cot_nmpc')))}: the "
                    "figure the paper's claim rests on, and not the strongest competitor.")
    return said


def markdown(results: dict, figures: set[str] | None = None) -> str:
    """The report; ``figures``: the names of the figures written (all when None)."""
    c = comparison(results)
    partial = " (partial sweep)" if results.get("complete") is False else ""
    lines = [f"# Results: UVG against TOPT+NMPC (Algorithm 1){partial}", "",
             "Generated by `uvg-ros report` from the `results.json` of `uvg-ros benchmark`;"
             " do not edit by hand (run both again).", "", "## What was run", ""]
    lines += _what_was_run(results)
    lines += ["## UVG against numerical optimisation", ""]
    lines += _claim(c)
    lines += ["", "## The paper's numbers next to ours", ""]
    lines += _paper_table(c, results)
    lines += ["", "## Where we differ", ""]
    lines += _differences(c, results)
    lines += ["", "## Points that failed", ""]
    lines += _failures(results)
    lines += ["", "## Figures", ""]
    lines += [f"![{title}](figures/{name})" for name, title in FIGURES
              if figures is None or name in figures]
    lines += ["", "## Every point", ""]
    lines += _point_tables(results)
    return "\n".join(lines) + "\n"


def _failures(results: dict) -> list[str]:
    failed = [(m, r) for m in ("uvg", "topt_nmpc") for r in results[m] if r["status"] != "ok"]
    if not failed:
        return ["None."]
    lines = []
    for method, r in failed:
        where = (f"a* = {r['a_star_deg']:g} deg" if method == "uvg"
                 else f"{_label(family(r))} v = {r['speed_mps']:.4f} m/s")
        lines.append(f"- {method} {where}: `{r['status']}` {r.get('detail', '')}")
    return lines


def _point_tables(results: dict) -> list[str]:
    lines = ["| a* (deg) | speed (m/s) | period (s) | COT | net COT | sin\\|a*\\| | "
             "clearance (mm) | torso mean (deg) | update (us) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results["uvg"]:
        torso = (r.get("torso_deg") or {}).get("mean")
        clearance = r.get("min_clearance_m")
        lines.append(f"| {r['a_star_deg']:g} | {_f(r.get('speed_mps'))} | "
                     f"{_f(r.get('step_period_s'))} | {_f(r.get('cot'), 4)} | "
                     f"{_f(r.get('cot_net'), 4)} | {_f(r['cot_theory'], 4)} | "
                     f"{_f(None if clearance is None else 1000 * clearance, 2)} | "
                     f"{_f(torso, 1)} | {_f(r.get('update_us'), 1)} |")
    lines += ["", "| objective | speed (m/s) | status | period (s) | J | COT TOPT | "
              "net COT TOPT | COT TOPT+NMPC | net COT TOPT+NMPC | torso mean (deg) | "
              "NMPC update (ms) | fallbacks |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted(results["topt_nmpc"], key=lambda r: (list(FAMILIES).index(family(r)),
                                                          r["speed_mps"])):
        torso = (r.get("torso_deg") or {}).get("mean")
        lines.append(f"| {family(r)} | {r['speed_mps']:.4f} | {r['status']} | "
                     f"{_f(r.get('step_period_s'))} | {_f(r.get('cost'), 4)} | "
                     f"{_f(r.get('cot_topt'), 4)} | {_f(r.get('cot_net_topt'), 4)} | "
                     f"{_f(r.get('cot_nmpc'), 4)} | {_f(r.get('cot_net_nmpc'), 4)} | "
                     f"{_f(torso, 1)} | {_f(r.get('update_ms'), 2)} | "
                     f"{r.get('fallbacks', 'n/a')} |")
    return lines


def _differences(c: dict, results: dict) -> list[str]:
    """Statements read off the comparison (no number typed in)."""
    out = []
    band = PAPER["uvg_band_mps"]
    if c["uvg_speeds"]:
        lo, hi = min(c["uvg_speeds"]), max(c["uvg_speeds"])
        if lo > band[1] or hi < band[0] or lo > PAPER["common_speed_mps"]:
            out.append(f"- Our design's UVG speeds ({lo:.3f} .. {hi:.3f} m/s) do not reach "
                       f"the paper's common speed {PAPER['common_speed_mps']} m/s: the "
                       "paper's design parameters ([19]) are not available and ours was "
                       "designed here (docs/design.md), so the common speed is the UVG "
                       "speed nearest to it that both methods walked.")
    for o, f in c["families"].items():
        if f["nmpc_topt_ratio"] and min(f["nmpc_topt_ratio"]) < 1:
            out.append(f"- At some speeds {_label(o)}+NMPC's walked COT is below its plan's "
                       "open-loop COT: the closed loop does not walk the planned step "
                       "exactly.")
        if len(f["nmpc_speeds"]) < f["rows"]:
            out.append(f"- {_label(o)}+NMPC walked {len(f['nmpc_speeds'])} of {f['rows']} "
                       "speeds; the paper reports solutions over its whole range. The "
                       "failures are listed below with their reasons.")
        if f["self_check"] and max(f["self_check"]) > 1.02:
            out.append(f"- {_label(o)}'s optimum is worse than UVG's own step in its "
                       "objective at some UVG speed (self-check above 1 + 2 %): a local "
                       "optimum there.")
    out += _postures(results)
    if c["uvg_clearance_m"] and min(c["uvg_clearance_m"]) < 0.001:
        out.append("- UVG's swing foot passes within a millimetre of the ground at some a* "
                   "(clearances above): on a real floor such a gait trips. The TOPT floor "
                   "is set below it so that UVG's step stays a feasible TOPT candidate.")
    if not out:
        out.append("- No qualitative difference from the paper's findings in the rows "
                   "above.")
    return out


def _torso_means(rows: list[dict]) -> list[float]:
    return [r["torso_deg"]["mean"] for r in rows if r.get("torso_deg")]


def _postures(results: dict) -> list[str]:
    """Where a TOPT family's torso is on the other side of the hip from UVG's (the
    figures show both as they are)."""
    uvg = _torso_means(ok_rows(results, "uvg"))
    if not uvg:
        return []
    out = []
    below = max(uvg) < 0
    for objective in families(results):
        other = [m for m in _torso_means(ok_rows(results, "topt_nmpc", objective))
                 if (m > 0) == below]
        if other:
            out.append(f"- {_label(objective)}+NMPC holds the torso "
                       f"{'above' if below else 'below'} the hip at {len(other)} speeds "
                       f"(mean {_span(other, 1, ' deg')}), where UVG's is "
                       f"{'below' if below else 'above'} it ({_span(uvg, 1, ' deg')}): "
                       "TOPT's bound |torso| <= 1.6 rad admits both postures, its "
                       "objectives see the torso's gravity load m g r cos(theta) alike "
                       "on both sides, and the continuation over speeds carries the "
                       "posture one solve finds to its neighbours.")
    return out


def write_report(results: dict, traces: dict, path: Path) -> Path:
    """``path`` (Markdown) and its figures in ``path.parent/figures``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    staging = path.parent / ".figures_tmp"
    figures = write_figures(results, traces, staging)
    target = path.parent / "figures"
    target.mkdir(exist_ok=True)
    for figure in figures:
        shutil.move(str(figure), target / figure.name)
    shutil.rmtree(staging, ignore_errors=True)
    path.write_text(markdown(results, {f.name for f in figures}))
    return path
