"""The documentation's accuracy and speed tables, generated from runs (never copied by hand).

    nice python scripts/docs_tables.py                 # demo, friction acceptance (all truths), bench --quick
    python scripts/docs_tables.py --quick              # friction acceptance --quick too
    python scripts/docs_tables.py --only accuracy      # or speed
    python scripts/docs_tables.py --bench-groups closed_loop,startup   # some of bench.py's groups
    python scripts/docs_tables.py --keep DIR / --reuse DIR             # keep the raw outputs / format them again

It runs what exists — ``identify demo``, ``scripts/friction_acceptance.py`` and ``scripts/bench.py`` —
each in its own process, reads what they print and writes Markdown tables, dated and with the
machine they ran on (CPU, cores, load, Python and library versions), into
``docs/_generated/accuracy.md`` and ``docs/_generated/speed.md``; ``docs/accuracy.md`` and
``docs/speed.md`` include them. Commit the generated files with the change that moved the numbers.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "_generated"
SCRIPTS = ROOT / "scripts"
LIBRARIES = ("numpy", "scipy", "pandas", "lmfit", "numba", "mcap")


@dataclass(frozen=True)
class Runs:
    """Runs commands, keeping their raw output in ``keep`` or reading it back from ``reuse``."""

    keep: Path | None = None
    reuse: Path | None = None

    def run(self, argv: list[str], key: str) -> tuple[str, float, str]:
        """stdout of a command run in a fresh process (stderr passed through), its wall time and the load
        average when it started; with ``reuse`` what an earlier run kept there instead, where it kept one."""
        if self.reuse is not None and (self.reuse / f"{key}.txt").exists():
            text = (self.reuse / f"{key}.txt").read_text(encoding="utf-8")
            text, _, load = text.rpartition("\nload average at the start: ")
            stdout, _, seconds = text.rpartition("\nwall seconds: ")
            return stdout, float(seconds), load.strip()
        load = _load()
        stdout, seconds = _run(argv)
        if self.keep is not None:
            self.keep.mkdir(parents=True, exist_ok=True)
            (self.keep / f"{key}.txt").write_text(f"{stdout}\nwall seconds: {seconds}\nload average at the start: {load}",
                                                   encoding="utf-8")
        return stdout, seconds, load


def _load() -> str:
    """The 1, 5 and 15 min load averages."""
    return ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "unknown"


def _run(argv: list[str]) -> tuple[str, float]:
    """stdout of a command run in a fresh process (stderr passed through), and its wall time."""
    t0 = time.perf_counter()
    done = subprocess.run(argv, cwd=ROOT, stdout=subprocess.PIPE, text=True, check=False)
    seconds = time.perf_counter() - t0
    if done.returncode not in (0, 1):  # friction_acceptance exits 1 when a check fails: still a result
        raise SystemExit(f"{' '.join(argv)}: exit status {done.returncode}")
    return done.stdout, seconds


def machine() -> list[str]:
    """Markdown lines naming the date and the machine."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = ", ".join(f"{name} {importlib.metadata.version(name)}" for name in LIBRARIES)
    shown, skip = [], False
    for arg in sys.argv[1:]:     # where the raw outputs were kept is the maker's business, not the reader's
        if skip or arg in ("--keep", "--reuse"):
            skip = not skip
            continue
        shown.append(arg)
    command = " ".join(["python scripts/docs_tables.py", *shown])
    return [f"Generated {datetime.date.today().isoformat()} by `{command}` on:", "",
            f"- CPU: {cpu}, {os.cpu_count()} cores (each run below states the load average, 1, 5 and 15 min, "
            f"when it started: other work on the machine slows the wall times)",
            f"- Python {platform.python_version()} ({platform.system()} {platform.release()}); {versions}",
            ""]


def _escape(cell: str) -> str:
    return cell.replace("|", "\\|")


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table."""
    return (["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
            + ["| " + " | ".join(_escape(c) for c in row) + " |" for row in rows] + [""])


# --- accuracy -------------------------------------------------------------------------------------

DEMO_ROW = re.compile(r"^(\S+(?: \S+)*?)\s+(\S+)\s+(\S+)\s+([-+]\d+\.\d %|–)\s+(\S+)\s+(\S.*)$")


def demo_section(runs: Runs) -> list[str]:
    with tempfile.TemporaryDirectory() as tmp:
        stdout, seconds, load = runs.run([sys.executable, "-m", "servopneu.identify.cli", "demo", "--out", tmp], "demo")
    rows, replays = [], []
    lines = stdout.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("parameter"))
    for line in lines[start + 1:]:
        if not line.strip():
            break
        m = DEMO_ROW.match(line.strip())
        if m:
            rows.append(list(m.groups()))
    replays = [line for line in lines if ": tracking RMS logged" in line]
    out = ["## `identify demo`: the paper's rig, identified from its default data set", "",
           f"The six LuGre parameters and the valve's mass flow at six points, true against identified "
           f"(`identify demo`, {seconds:.0f} s wall including the start-up, at a load average of {load}):", ""]
    out += table(["parameter", "true", "identified", "error", "± stderr", "unit"], rows)
    out += ["Each tracking log replayed with the identified bundle (`identify validate`):", ""]
    out += [f"- {line}" for line in replays] + [""]
    return out


RUN_LINE = re.compile(r"^(?P<name>.+) \[(?P<fmt>\w+)\]: (?P<logs>\d+) s of logs, (?P<windows>\d+) windows, "
                      r"(?P<seconds>[\d.]+) s; stick-slip in (?P<stuck>\d+) motion logs$")
PARAM_LINE = re.compile(r"^\s+(?P<n>\w+)\s+(?P<value>\S+)\s+truth\s+(?P<truth>\S+)\s+error\s+(?P<err>[-+]?[\d.]+) % "
                        r"\(tol (?P<tol>\d+) %\)\s+z\s+(?P<z>[-+]?[\d.]+|nan|[-+]?inf)\s+(?P<ok>ok|FAIL)$")


def acceptance_section(runs: Runs, quick: bool) -> list[str]:
    argv = [sys.executable, str(SCRIPTS / "friction_acceptance.py")] + (["--quick"] if quick else [])
    stdout, seconds, load = runs.run(argv, "friction_acceptance")
    fits: list[tuple[dict[str, str], list[dict[str, str]]]] = []
    for line in stdout.splitlines():
        if m := RUN_LINE.match(line):
            fits.append((m.groupdict(), []))
        elif (m := PARAM_LINE.match(line)) and fits:
            fits[-1][1].append(m.groupdict())
    names = [p["n"] for p in fits[0][1]] if fits else []
    rows = []
    for head, params in fits:
        cells = [f"{p['err']} % (z {p['z']}){'' if p['ok'] == 'ok' else ' **fail**'}" for p in params]
        rows.append([head["name"], head["fmt"], head["logs"], head["stuck"], *cells, head["seconds"]])
    tolerances = " ".join(f"{p['n']} {p['tol']} %" for p in fits[0][1]) if fits else ""
    verdict = stdout.strip().splitlines()[-1] if stdout.strip() else "(no output)"
    out = ["## `identify friction` on truths the tests do not use", "",
           f"`python scripts/friction_acceptance.py{' --quick' if quick else ''}` ({seconds / 60:.1f} min at a load "
           f"average of {load}): four "
           f"friction truths under the lab's closed loop with realistic sensors, "
           f"{'as ROS 2 logs' if quick else 'each as workbench and as ROS 2 logs'}; per parameter the relative error and z = (identified − true) / stderr. Tolerances: "
           f"{tolerances}; a check passes when the error is inside its tolerance and |z| < 3. Verdict: "
           f"**{verdict}**.", ""]
    out += table(["truth", "format", "s of logs", "stick-slip logs", *names, "fit s"], rows)
    failed = [f"{head['name']} [{head['fmt']}] {p['n']} {p['err']} % (tolerance {p['tol']} %, z {p['z']})"
              for head, params in fits for p in params if p["ok"] != "ok"]
    if failed:
        out += ["Failed checks: " + "; ".join(failed) + ".", ""]
    return out


# --- speed ----------------------------------------------------------------------------------------

def bench_descriptions() -> dict[str, str]:
    """The benchmark lines' descriptions, from scripts/bench.py's docstring (``name  text`` lines)."""
    import ast

    doc = ast.get_docstring(ast.parse((SCRIPTS / "bench.py").read_text(encoding="utf-8"))) or ""
    described: dict[str, str] = {}
    last = None
    for line in doc.splitlines():
        if m := re.match(r"^(\w[\w*<>]*)\s+(\S.*)$", line):
            last = m.group(1)
            described[last] = m.group(2)
        elif last and line.startswith(" ") and line.strip():
            described[last] += " " + line.strip()
        else:
            last = None
    return described


def _describe(name: str, described: dict[str, str]) -> str:
    """A line's description: its own, else that of the first pattern (``log_read_*``, ``longlog_<N>s_*``)
    it matches."""
    if name in described:
        return described[name]
    for pattern, text in described.items():
        if re.match(re.escape(pattern).replace(r"\*", ".*").replace("<N>", r"\d+"), name):
            return f"({pattern}) {text}"
    return ""


def speed_section(runs: Runs, quick_bench: bool, groups: list[str] | None) -> list[str]:
    stdout, seconds, loads = "", 0.0, []
    for group in groups or [None]:
        argv = [sys.executable, str(SCRIPTS / "bench.py")] + (["--quick"] if quick_bench else []) \
            + (["--only", group] if group else [])
        out, took, load = runs.run(argv, f"bench-{group}" if group else "bench")
        stdout, seconds = stdout + out, seconds + took
        loads.append(f"{group or 'all'}: {load}")
    described = bench_descriptions()
    rows = []
    for line in stdout.splitlines():
        if m := re.match(r"^(\w+): (\S+)$", line.strip()):
            rows.append([f"`{m.group(1)}`", m.group(2), _describe(m.group(1), described)])
    which = " --only GROUP" if groups else ""
    out = [f"## `python scripts/bench.py{' --quick' if quick_bench else ''}{which}`", "",
           f"One run ({seconds / 60:.1f} min){'; GROUP in ' + ', '.join(groups) if groups else ', every group'}. "
           f"Load average when each started: {'; '.join(loads)}. Wall times depend on the machine's load; ratios "
           f"are measured against a baseline in the same run.", ""]
    return out + table(["line", "value", "what"], rows)


def write(path: Path, title: str, body: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(["<!-- generated by scripts/docs_tables.py: do not edit by hand -->", "", *body]).rstrip() + "\n"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    print(f"wrote {path.relative_to(ROOT)} ({title})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="friction acceptance --quick (ROS 2 only, fewer speeds)")
    parser.add_argument("--full-bench", action="store_true", help="scripts/bench.py without --quick (the hour log)")
    parser.add_argument("--only", choices=("accuracy", "speed"), help="one of the two pages")
    parser.add_argument("--bench-groups", metavar="LIST",
                        help="comma-separated scripts/bench.py groups (default all), each run as its own --only")
    parser.add_argument("--keep", type=Path, metavar="DIR", help="also keep each run's raw output in DIR")
    parser.add_argument("--reuse", type=Path, metavar="DIR", help="format the raw outputs kept in DIR instead of running")
    args = parser.parse_args(argv)
    runs = Runs(args.keep, args.reuse)
    if args.only in (None, "accuracy"):
        head = machine()
        write(OUT / "accuracy.md", "accuracy", head + demo_section(runs) + acceptance_section(runs, args.quick))
    if args.only in (None, "speed"):
        head = machine()
        groups = args.bench_groups.split(",") if args.bench_groups else None
        write(OUT / "speed.md", "speed", head + speed_section(runs, not args.full_bench, groups))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
