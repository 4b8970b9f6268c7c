"""RS-MAA* (the peer) beside this library's exact planners, case by case, one process at a time.

RS-MAA* (Koops, Jansen, Junges, Simão, IJCAI 2023) is run from its plain-Python reference
implementation, repository mahdial-husseini/RSSDA (``baselines/decPOMDP.py``), as its own
``benchmarks/sdec_tiger.py``, ``sdec_mars.py`` and ``sdec_box.py`` run it with
``TRIGGER_MODE = "decentralized_RSMAA"`` and every other setting at its default (exact
search, lossless clustering); ``benchmarks/peer_driver.py`` does that under the peer's own
Python. The peer is not a dependency of decpomdp: its checkout is named by ``--peer``.

Run::

    .venv/bin/python benchmarks/peer.py --peer PATH/TO/RSSDA --peer-python PATH/TO/python \
        [--cases dectiger:6 Mars:4 ...] [--solvers peer exact fbhsvi] [--time-limit 600] \
        [--out docs/data/peer/records.json] [--page docs/peer.md] [--json]

    .venv/bin/python benchmarks/peer.py --render [--out RECORD] [--page docs/peer.md]

Each solve is its own subprocess, one after another, never two at once: the peer through
the driver, ours as ``decpomdp plan PROBLEM --horizon H --discount 1 --json --quiet
--time-limit T`` (``exact``: GMAA*-ICE; ``fbhsvi`` with ``--recursion H-1`` on Dec-Tiger
and ``--recursion 3`` on Mars, the best-known tuning). Per solve it records the wall
seconds of the subprocess, the solver's seconds as the solver reports them (ours: the
JSON's ``seconds``; the peer: its ``Planning Time`` or ``Time (solving)`` line), the peak
resident memory of the child (``ru_maxrss`` of ``os.wait4``), the value, the upper bound
where the solver has one, and whether the value is proven optimal (ours: the JSON's
``optimal``; the peer: its A* search finished, which returns the optimum). A child still
running ``T`` plus ``GRACE`` seconds after its start is killed (``timeout``); ours stops
itself at ``T`` with its bounds first. Where the peer and one of ours both prove a case,
their values must agree to 1e-6 (the two read their own copies of the models): the record
says where they do not. The record is written atomically to ``--out``; ``--render`` prints
the page's table from a record without running anything, and ``--page`` writes it between
the page's marker comments.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from decpomdp import _blocks
from decpomdp._atomic import atomic_write_text
from decpomdp.problems.optima import known_optimum

ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "benchmarks" / "peer_driver.py"
RECORD = ROOT / "docs" / "data" / "peer" / "records.json"
PAGE = ROOT / "docs" / "peer.md"
MARKERS = _blocks.markers("peer-bench")

#: Our problem names and the peer's script for each (its own copy of the model).
PEER_SCRIPTS = {"dectiger": "sdec_tiger", "Mars": "sdec_mars", "boxPushingUAI07": "sdec_box"}
DEFAULT_CASES = ("dectiger:6", "dectiger:7", "dectiger:8", "dectiger:9", "dectiger:10",
                 "Mars:4", "Mars:5", "boxPushingUAI07:3", "boxPushingUAI07:4")
#: The record's problems in their order (a --merge run keeps the cases it does not rerun).
CASE_ORDER = {name: i for i, name in enumerate(dict.fromkeys(c.split(":")[0]
                                                             for c in DEFAULT_CASES))}
#: ``default``: ``decpomdp plan`` with no method (FB-HSVI, its defaults); ``fbhsvi``: the
#: same planner at the recursion depth that was the best known before the default chose it.
SOLVERS = ("peer", "default", "exact", "fbhsvi")
DEFAULT_SOLVERS = ("peer", "default", "exact")
#: The peer's commit this benchmark was written against (an archive has no .git to ask).
PEER_COMMIT = "90b33e7"
#: Seconds past the time limit before a child is killed: start-up, and ours writing its result.
GRACE = 30.0
#: Largest difference between two proven values that still counts as the same model.
TOLERANCE = 1e-6


def recursion(problem: str, horizon: int) -> int:
    """FB-HSVI's best-known ``--recursion`` (0: off): H - 1 on Dec-Tiger, 3 on Mars."""
    return {"dectiger": horizon - 1, "Mars": 3}.get(problem, 0)


def commands(solver: str, problem: str, horizon: int, args: argparse.Namespace) -> list[str]:
    """The command line of one solve."""
    if solver == "peer":
        return [args.peer_python, str(DRIVER), str(args.peer), PEER_SCRIPTS[problem],
                str(horizon)]
    line = [sys.executable, "-m", "decpomdp", "plan", problem, "--horizon", str(horizon),
            "--discount", "1", "--json", "--quiet", "--time-limit", f"{args.time_limit:g}"]
    if solver == "exact":
        line += ["--method", "exact"]
    if solver == "fbhsvi":
        line += ["--method", "fbhsvi"]
        if recursion(problem, horizon):
            line += ["--recursion", str(recursion(problem, horizon))]
    return line


def run_child(command: list[str], limit: float, cwd: Path, env: dict[str, str]) -> dict[str, Any]:
    """Run ``command`` to its end or kill it ``limit`` seconds after its start.

    Returns its output, wall seconds, peak resident memory (``ru_maxrss``, KiB on Linux,
    from ``os.wait4``), exit code and whether it was killed.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        start = time.perf_counter()
        proc = subprocess.Popen(command, stdout=out, stderr=err, cwd=cwd, env=env,
                                start_new_session=True)
        killed = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - start > limit:
                os.killpg(proc.pid, signal.SIGKILL)  # its own session: it and its children
                killed = True
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.1)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
        out.seek(0)
        err.seek(0)
        return {"stdout": out.read(), "stderr": err.read(), "wall_seconds": wall,
                "peak_kib": usage.ru_maxrss, "returncode": proc.returncode, "killed": killed}


def peer_seconds(stdout: str) -> float | None:
    """The peer's own solving time: ``Planning Time: Xs`` (tiger, mars) or ``Time (solving)``."""
    found = re.findall(r"(?:Planning Time|Time \(solving\)): ([0-9.]+)s", stdout)
    return float(found[-1]) if found else None


def measure(solver: str, child: dict[str, Any], limit: float) -> dict[str, Any]:
    """One solve's entry of the record from its child's output."""
    entry: dict[str, Any] = {key: child[key] for key in ("wall_seconds", "peak_kib",
                                                          "returncode")}
    entry.update(value=None, upper=None, proven=False, solver_seconds=None)
    if solver == "peer":
        found = re.findall(r"^PEER_RESULT (.*)$", child["stdout"], re.M)
        entry["solver_seconds"] = peer_seconds(child["stdout"])
        if found:
            value = json.loads(found[-1])["value"]
            if value == "MO":  # the peer's built-in memory limit (memory_limit_gb, 16 GB)
                entry["status"] = "memory"
            elif entry["solver_seconds"] is not None and entry["solver_seconds"] > limit:
                entry.update(status="timeout", value_after_limit=value)  # done in the grace
            else:
                entry.update(status="ok", value=value, proven=True)
        else:
            entry["status"] = "timeout" if child["killed"] else "error"
    else:
        try:
            result = json.loads(child["stdout"])
        except json.JSONDecodeError:
            result = None
        if result is None:
            entry["status"] = "timeout" if child["killed"] else "error"
        else:
            entry.update(value=result["value"], upper=result["upper"],
                         proven=bool(result["optimal"]), solver_seconds=result["seconds"],
                         budget=result["budget"], work=result["work"])
            entry["status"] = ("ok" if result["optimal"] else
                               {"time": "timeout"}.get(result["budget"], result["budget"]))
    if entry["status"] == "error":
        entry["stderr_tail"] = (child["stderr"] or child["stdout"])[-2000:]
    return entry


def model_check(solves: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The peer's proven value against each of ours that is proven: agree within 1e-6?"""
    peer = solves.get("peer")
    if not peer or not peer["proven"]:
        return None
    against = {name: e["value"] - peer["value"] for name, e in solves.items()
               if name != "peer" and e["proven"]}
    if not against:
        return None
    return {"against": sorted(against), "max_difference": max(abs(d) for d in against.values()),
            "agree": all(abs(d) <= TOLERANCE for d in against.values())}


def bounds_check(solves: dict[str, dict[str, Any]]) -> dict[str, Any] | None:
    """The peer's proven value against the bounds of each of ours that stopped unproven."""
    peer = solves.get("peer")
    if not peer or not peer["proven"]:
        return None
    bracketed = {name: e["value"] - TOLERANCE <= peer["value"] <= e["upper"] + TOLERANCE
                 for name, e in solves.items()
                 if name != "peer" and not e["proven"] and e["value"] is not None
                 and e["upper"] is not None}
    if not bracketed:
        return None
    return {"against": sorted(bracketed), "within": all(bracketed.values())}


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()


def machine() -> dict[str, Any]:
    """uname, CPU model, cores and memory of this machine."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    uname = " ".join(part for part in platform.uname() if part)
    return {"uname": uname, "cpu": cpu, "cores": os.cpu_count(),
            "memory_gib": round(memory / 2**30, 1)}


def peer_commit(path: Path) -> str:
    """The checkout's commit if it is a git work tree, else the one this script expects."""
    if (path / ".git").exists():
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=path,
                              capture_output=True, text=True, check=True).stdout.strip()
    return PEER_COMMIT


def parse_case(text: str) -> tuple[str, int]:
    problem, _, horizon = text.partition(":")
    if problem not in PEER_SCRIPTS or not horizon.isdigit():
        raise argparse.ArgumentTypeError(
            f"{text!r}: PROBLEM:H with PROBLEM one of {', '.join(PEER_SCRIPTS)}")
    return problem, int(horizon)


def run(args: argparse.Namespace, argv: list[str]) -> dict[str, Any]:
    """Every case and solver, one subprocess at a time; the record."""
    dirty = _git("status", "--porcelain", "--untracked-files=no")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONDONTWRITEBYTECODE="1")
    version = subprocess.run([args.peer_python, "--version"], capture_output=True, text=True,
                             check=True).stdout.strip()
    record: dict[str, Any] = {
        "what": "RS-MAA* (peer) beside decpomdp's exact and fbhsvi planners, undiscounted",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine(),
        "ours": {"commit": _git("rev-parse", "--short", "HEAD") + ("+dirty" if dirty else ""),
                 "python": platform.python_version()},
        "peer": {"repository": "mahdial-husseini/RSSDA", "commit": peer_commit(args.peer),
                 "path": str(args.peer), "python": version,
                 "entry": "baselines/decPOMDP.py via benchmarks/sdec_{tiger,mars,box}.py, "
                          "TRIGGER_MODE = 'decentralized_RSMAA', defaults otherwise"},
        "command": shlex.join(["benchmarks/peer.py", *argv]),
        "time_limit": args.time_limit, "grace": GRACE, "tolerance": TOLERANCE,
        "env": {"OPENBLAS_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"},
        "cases": [],
    }
    earlier: dict[tuple[str, int], dict[str, Any]] = {}
    untouched: list[dict[str, Any]] = []  # --merge: the record's cases this run leaves alone
    if args.merge:
        old = json.loads(args.out.read_text())
        rerun_cases = set(args.cases)
        untouched = [case for case in old["cases"]
                     if (case["problem"], case["horizon"]) not in rerun_cases]
        for case in old["cases"]:
            for entry in case["solves"].values():  # records from before entries named them
                entry.setdefault("ours_commit", old["ours"]["commit"])
                entry.setdefault("date", old["date"])
            earlier[(case["problem"], case["horizon"])] = case["solves"]
        record["merged"] = old.get("merged", [{"command": old["command"],
                                               "ours": old["ours"]["commit"],
                                               "date": old["date"]}])
        record["merged"].append({"command": record["command"],
                                 "ours": record["ours"]["commit"], "date": record["date"]})
    for problem, horizon in args.cases:
        optimum = known_optimum(problem, 1.0, horizon)
        case: dict[str, Any] = {"problem": problem, "horizon": horizon,
                                "published": None if optimum is None else optimum.value,
                                "solves": {}}
        for solver in args.solvers:
            line = commands(solver, problem, horizon, args)
            with tempfile.TemporaryDirectory() as scratch:
                # the peer runs in a scratch folder: nothing lands in its checkout
                cwd = Path(scratch) if solver == "peer" else ROOT
                child = run_child(line, args.time_limit + GRACE, cwd,
                                  dict(env, NUMBA_CACHE_DIR=scratch) if solver == "peer"
                                  else env)
            entry = measure(solver, child, args.time_limit)
            entry["command"] = shlex.join(line)
            entry["ours_commit"] = record["ours"]["commit"]
            entry["date"] = record["date"]
            case["solves"][solver] = entry
            print(f"{problem} h{horizon} {solver}: {entry['status']} value {entry['value']} "
                  f"wall {entry['wall_seconds']:.1f} s", file=sys.stderr, flush=True)
        if args.merge:  # the other solvers' entries of the record this run adds to
            kept = earlier.get((problem, horizon), {})
            rerun = dict(case["solves"])
            case["solves"] = {name: rerun[name] if name in rerun else kept[name]
                              for name in SOLVERS if name in rerun or name in kept}
        case["model_check"] = model_check(case["solves"])
        case["bounds_check"] = bounds_check(case["solves"])
        record["cases"].append(case)
        atomic_write_text(args.out, json.dumps(_with(record, untouched), indent=1) + "\n")
    record = _with(record, untouched)
    atomic_write_text(args.out, json.dumps(record, indent=1) + "\n")
    return record


def _with(record: dict[str, Any], untouched: list[dict[str, Any]]) -> dict[str, Any]:
    """``record`` with the earlier record's ``untouched`` cases, all in (problem, horizon)
    order: a ``--merge`` run over some cases keeps the others as they were."""
    cases = sorted(record["cases"] + untouched,
                   key=lambda c: (CASE_ORDER.get(c["problem"], len(CASE_ORDER)), c["horizon"]))
    return {**record, "cases": cases}


LABELS = {"peer": "RS-MAA* (peer)", "default": "default (fbhsvi, no flags)",
          "exact": "exact (GMAA*-ICE)", "fbhsvi": "fbhsvi"}


def _num(value: float | None, digits: int) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def render(record: dict[str, Any]) -> str:
    """The page's section: what ran, where, and one row per case and solver."""
    m, ours, peer = record["machine"], record["ours"], record["peer"]
    commits = sorted({e.get("ours_commit", ours["commit"]) for c in record["cases"]
                      for name, e in c["solves"].items() if name != "peer"})
    at = " and ".join(f"`{c}`" for c in commits)
    if "merged" in record:
        at += " (" + "; ".join(f"`{r['command']}` at `{r['ours']}` on {r['date'][:10]}"
                               for r in record["merged"]) + ")"
    lines = [f"Recorded {record['date'][:10]} on {m['cpu']}, {m['cores']} cores, "
             f"{m['memory_gib']:g} GiB (`{m['uname']}`); decpomdp at {at} "
             f"(Python {ours['python']}), the peer {peer['repository']} at "
             f"`{peer['commit']}` ({peer['python']}); at most {record['time_limit']:g} s per "
             f"solve, single runs.", "",
             "| problem | H | published | solver | status | value | upper | proven "
             "| wall s | solver s | peak MiB |",
             "|---|---:|---:|---|---|---:|---:|---|---:|---:|---:|"]
    for case in record["cases"]:
        for solver, e in case["solves"].items():
            label = LABELS[solver]
            if solver == "fbhsvi":
                found = re.search(r"--recursion (\d+)", e["command"])
                label += f" `--recursion {found.group(1)}`" if found else ""
            upper = "" if e["upper"] is None or e["proven"] else _num(e["upper"], 6)
            lines.append(
                f"| {case['problem']} | {case['horizon']} | {_num(case['published'], 4)} "
                f"| {label} | {e['status']} | {_num(e['value'], 6)} | {upper} "
                f"| {'yes' if e['proven'] else 'no'} | {e['wall_seconds']:.1f} "
                f"| {_num(e['solver_seconds'], 2)} | {e['peak_kib'] / 1024:.0f} |")
    checks = [(c["problem"], c["horizon"], c["model_check"]) for c in record["cases"]
              if c["model_check"] is not None]
    wrong = [f"{p} h{h} (difference {c['max_difference']:.2e})" for p, h, c in checks
             if not c["agree"]]
    lines.append("")
    if not checks:
        lines.append("Model check: no case is proven by both sides.")
    elif wrong:
        lines.append(f"Model check: the values differ by more than {record['tolerance']:g} "
                     f"on {', '.join(wrong)}: the two copies of the model differ there.")
    else:
        largest = max(c["max_difference"] for _, _, c in checks)
        lines.append(f"Model check: on the {len(checks)} cases proven by both sides the "
                     f"values agree to {record['tolerance']:g} (largest difference "
                     f"{largest:.1e}).")
    brackets = [(c["problem"], c["horizon"], c["bounds_check"]) for c in record["cases"]
                if c.get("bounds_check") is not None]
    if brackets:
        outside = [f"{p} h{h}" for p, h, c in brackets if not c["within"]]
        where = ", ".join(f"{p} h{h}" for p, h, _ in brackets)
        lines.append(f"Where the peer proves a case and one of ours stops unproven ({where}), "
                     + (f"the peer's value lies outside our bounds on {', '.join(outside)}."
                        if outside else "the peer's value lies within our bounds."))
    return "\n".join(lines)


def quoted(text: str) -> str:
    """The table of a page: what lies between its marker comments, on lines of its own."""
    return _blocks.block(text, "peer-bench", where="the peer page")


def write_page(page: Path, table: str) -> None:
    """Put ``table`` between the page's marker comments (each on a line of its own)."""
    atomic_write_text(page, _blocks.replace_block(page.read_text(), "peer-bench", table,
                                                  where=str(page)))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--peer", type=Path, metavar="PATH",
                        help="the RSSDA checkout (commit 90b33e7)")
    parser.add_argument("--peer-python", default="python3", metavar="PATH",
                        help="the peer's interpreter, with numpy, numba, psutil, pandas "
                             "(default python3)")
    parser.add_argument("--cases", nargs="+", type=parse_case, metavar="PROBLEM:H",
                        default=[parse_case(c) for c in DEFAULT_CASES],
                        help=f"default: {' '.join(DEFAULT_CASES)}")
    parser.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(DEFAULT_SOLVERS),
                        help=f"default: {' '.join(DEFAULT_SOLVERS)}")
    parser.add_argument("--merge", action="store_true",
                        help="keep the other solvers' entries of the record at --out (each "
                             "entry names the commit and date it ran at)")
    parser.add_argument("--time-limit", type=float, default=600.0, metavar="SECONDS",
                        help="per solve (default 600); the child is killed "
                             f"{GRACE:g} s later")
    parser.add_argument("--out", type=Path, default=RECORD, metavar="PATH",
                        help="the record (default docs/data/peer/records.json)")
    parser.add_argument("--render", action="store_true",
                        help="only print the table of the record at --out (runs nothing)")
    parser.add_argument("--page", type=Path, default=None, metavar="PATH",
                        help="also write the table into this page between its markers "
                             "(docs/peer.md)")
    parser.add_argument("--json", action="store_true", help="print the record as JSON")
    args = parser.parse_args(argv)
    if args.render:
        record = json.loads(args.out.read_text())
    else:
        if args.peer is None or not (args.peer / "baselines" / "decPOMDP.py").is_file():
            parser.error("--peer PATH: an RSSDA checkout with baselines/decPOMDP.py")
        args.peer = args.peer.resolve()
        record = run(args, argv)
    table = render(record)
    print(json.dumps(record, indent=1) if args.json else table)
    if args.page is not None:
        write_page(args.page, table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
