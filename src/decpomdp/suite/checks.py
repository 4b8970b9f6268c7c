"""Checks inside a suite run (SPEC 11): what must hold between the rows of one
(problem, criterion), whatever the methods found.

- every decentralized value is at most the centralized bound's upper end and the MMDP
  (a sampled mean within 4 standard errors: it is an estimate);
- the bound's lower end is at most its upper end, and its upper end at most the MMDP;
- every value the exact planner proves equals the known optimum where one is known
  (:mod:`decpomdp.problems.optima`, within its tolerance), at every horizon it proves;
- a proven optimum is never below a heuristic planner's value (MBDP, JESP, controllers);
- FB-HSVI's upper bound (a bound on decentralized play) is at least every decentralized
  value (a sampled mean within 4 standard errors) and at most the centralized bound's upper
  end, and a value it proves equals the known optimum;
- every learner's mean (the joint and factored learners', the MARL rows') is above uniform
  random's.

Each check is a dict ``{problem, criterion, check, method, passed, detail}``; a failed one
fails the run's exit status, never silently.
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any

__all__ = ["run_checks", "EXACT_TOLERANCE", "SAMPLED_SIGMAS"]

#: Slack for comparing exact values (floating-point sums of up to H * |S| terms).
EXACT_TOLERANCE = 1e-7
#: How many standard errors a sampled mean may lie above an upper bound.
SAMPLED_SIGMAS = 4.0
_HEURISTIC = ("mbdp", "jesp", "controllers")
_LEARNERS = ("learner", "factored", "ctde", "marl")


def _slack(scale: float) -> float:
    return EXACT_TOLERANCE * max(1.0, abs(scale))


def run_checks(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every check of every (problem, criterion) group of ``records`` (suite order)."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        if r.get("status") == "ok" and r.get("horizon") is not None:
            groups[(r["problem"], r["criterion"])].append(r)
    out: list[dict[str, Any]] = []
    for (problem, criterion), rows in groups.items():
        def check(name: str, method: str, passed: bool, detail: str,
                  where: tuple[str, str] = (problem, criterion)) -> None:
            out.append({"problem": where[0], "criterion": where[1], "check": name,
                        "method": method, "passed": bool(passed), "detail": detail})

        _upper_checks(rows, check)
        _exact_checks(rows, check)
        _occupancy_checks(rows, check)
        _learner_checks(rows, check)
    return out


def _value(r: dict) -> float | None:
    v = r.get("value")
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def _sampled_slack(r: dict) -> float:
    """How far a row's value may lie above a bound: 4 standard errors of a sampled mean."""
    return SAMPLED_SIGMAS * float(r.get("stderr") or 0.0) if r.get("sampled") else 0.0


def _upper_checks(rows: list[dict], check) -> None:
    bounds = [r for r in rows if r["kind"] == "bound" and r.get("upper") is not None]
    mmdps = [(f"the MMDP ({r['method']})", _value(r)) for r in rows
             if r["kind"] == "mmdp" and _value(r) is not None]
    tops = [(f"the bound's upper end ({r['method']})", float(r["upper"])) for r in bounds] + mmdps
    for r in bounds:
        lower = _value(r)
        if lower is not None:
            check("bound lower <= upper", r["method"], lower <= r["upper"] + _slack(lower),
                  f"[{lower:.6g}, {r['upper']:.6g}]")
        for name, top in mmdps:
            check("bound upper <= MMDP", r["method"], r["upper"] <= top + _slack(top),
                  f"{r['upper']:.6g} vs {name} {top:.6g}")
    for r in rows:
        value = _value(r)
        if not r.get("decentralized") or value is None:
            continue
        slack = _sampled_slack(r)
        for name, top in tops:
            check("decentralized <= upper bounds", r["method"],
                  value - slack <= top + _slack(top),
                  f"{value:.6g}" + (f" (- {slack:.3g})" if slack else "") + f" vs {name} "
                  f"{top:.6g}")


def _exact_checks(rows: list[dict], check) -> None:
    from decpomdp.problems.optima import known_optimum

    for r in rows:
        if r["kind"] != "exact":
            continue
        for h, value in r.get("proven", []):
            known = known_optimum(r["problem"], r["discount"], int(h))
            if known is not None:
                check("exact = known optimum", r["method"], known.matches(value),
                      f"horizon {int(h)}: {value:.10g} vs {known.value:.10g} ({known.source})")
        if not r.get("optimal") or _value(r) is None:
            continue
        for other in rows:
            if other["kind"] in _HEURISTIC and _value(other) is not None:
                check("exact >= heuristic planners", f"{r['method']} vs {other['method']}",
                      r["value"] >= other["value"] - _slack(r["value"]),
                      f"{r['value']:.10g} vs {other['value']:.10g}")


def _occupancy_checks(rows: list[dict], check) -> None:
    from decpomdp.problems.optima import known_optimum

    bounds = [float(r["upper"]) for r in rows
              if r["kind"] == "bound" and r.get("upper") is not None]
    for r in rows:
        if r["kind"] != "fbhsvi" or r.get("upper") is None:
            continue
        upper = float(r["upper"])
        for top in bounds:
            check("FB-HSVI upper <= bound upper", r["method"], upper <= top + _slack(top),
                  f"{upper:.6g} vs the centralized bound's upper end {top:.6g}")
        for other in rows:
            value = _value(other)
            if not other.get("decentralized") or value is None or other is r:
                continue
            slack = _sampled_slack(other)
            check("decentralized <= FB-HSVI upper", other["method"],
                  value - slack <= upper + _slack(upper),
                  f"{value:.6g}" + (f" (- {slack:.3g})" if slack else "")
                  + f" vs {r['method']}'s upper {upper:.6g}")
        known = known_optimum(r["problem"], r["discount"], int(r["horizon"]))
        if r.get("optimal") and known is not None and _value(r) is not None:
            check("FB-HSVI = known optimum", r["method"], known.matches(float(r["value"])),
                  f"horizon {r['horizon']}: {r['value']:.10g} vs {known.value:.10g} "
                  f"({known.source})")


def _learner_checks(rows: list[dict], check) -> None:
    randoms = [r for r in rows if r["kind"] == "random" and _value(r) is not None]
    for r in rows:
        if r["kind"] not in _LEARNERS or _value(r) is None:
            continue
        for random in randoms:
            check("learner > random", f"{r['method']} vs {random['method']}",
                  r["value"] > random["value"],
                  f"{r['value']:.6g} ± {r.get('stderr') or 0:.3g} vs "
                  f"{random['value']:.6g} ± {random.get('stderr') or 0:.3g}")
