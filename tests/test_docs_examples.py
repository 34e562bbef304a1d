"""The examples of the README and of the documentation pages run as written and print what they show.

Convention for examples in ``README.md`` and ``docs/**/*.md`` (everyone adding one follows it):

- A ```` ```python ```` block that prints must be followed directly (blank lines aside) by a
  ```` ```text ```` block holding what it prints. A python block that prints and shows no output
  fails here, with the output to paste.
- A ```` ```console ```` block holds commands, each on a line starting with ``$ ``, each followed by
  what it prints; the commands it may run are ``identify ...`` (or ``servopneu ...``) and ``python -m
  servopneu.datasets ...`` (run in-process; ``*`` and ``?`` expand as in a shell). Other blocks (```` ```bash ````,
  ```` ```toml ````, ```` ```json ````, plain ```` ``` ````) are not run. A command exits with status 0, or with
  status 2 where its output shows the one-line ``identify: error: ...`` (stderr is then compared as well);
  one whose output shows a Ctrl-C (a line starting ``^C``) is skipped.
- Where they run: each README block in a scratch directory of its own; the blocks of a docs page one after
  the other in one scratch directory and one Python namespace per page, as a reader following the page
  in one shell and one interpreter would (a later block uses what an earlier one wrote or defined).
- A block that runs a full pipeline (``identify demo``, ``friction``, ``validate``, ``batch``, ``plan`` or
  ``export``, or their library functions, or a plan's rehearsal) is marked ``slow`` (run by ``python -m pytest -m slow``), and so is every block after
  it on a docs page.
- Expected and printed output are compared line by line, blank lines and spacing ignored, token by
  token: a number with a decimal point or an exponent may differ by ``REL_TOL`` (1 %) of the shown
  value or by one unit in its last shown digit, whichever is larger (``1.29`` accepts 1.28 to 1.30,
  ``86.10`` accepts 85.24 to 86.96); an integer (a count, an index) must be equal; any other text must
  be equal. A line ``...`` stands for any number of lines (none included); a token ``...`` within a
  line stands for any number of tokens of that line (a wall time: ``seed 0, ... s``).
- A value shown with a standard error that is at least half its size, ``54.837 +- 50.4``, is one the data
  do not determine: its digits are not compared. The printed pair matches when the printed value lies in
  the shown interval (value ± stderr) and its printed stderr is again at least half its size.
"""

from __future__ import annotations

import contextlib
import difflib
import glob
import io
import math
import re
import shlex
import shutil
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: relative tolerance of a shown decimal number (see the module docstring)
REL_TOL = 0.01
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", flags=re.S | re.M)
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")
ELLIPSIS = "..."
#: a shown stderr at least this fraction of its value marks the value as undetermined (compared by interval)
WIDE = 0.5
PLUS_MINUS = ("+-", "±")
#: a shown one-line error: the command is expected to exit with status 2
ERROR_LINE = re.compile(r"^(?:identify|servopneu): error: ", flags=re.M)
#: a shown interrupt (Ctrl-C), which an example cannot reproduce
INTERRUPT = re.compile(r"^\^C", flags=re.M)
#: what makes a block slow: the full pipelines, as commands and as library calls
SLOW = re.compile(r"^\$ (?:identify|servopneu) (?:demo|friction|validate|batch|plan|export)\b"
                  r"|\b(?:identify_friction|validate_bundle|run_batch|run_demo|rehearse)\(", flags=re.M)


@dataclass(frozen=True)
class Block:
    """A fenced block of the README: language, text, line number of its opening fence."""

    lang: str
    text: str
    line: int


def readme_blocks(text: str) -> list[Block]:
    return [Block(m.group(1), m.group(2), text.count("\n", 0, m.start()) + 1) for m in FENCE.finditer(text)]


def python_examples(blocks: list[Block]) -> list[tuple[Block, Block | None]]:
    """Each python block with the text block right after it (None when the next block is not text)."""
    out = []
    for k, block in enumerate(blocks):
        if block.lang == "python":
            after = blocks[k + 1] if k + 1 < len(blocks) and blocks[k + 1].lang == "text" else None
            out.append((block, after))
    return out


def console_commands(block: Block) -> list[tuple[str, str]]:
    """(command, expected output) pairs of a console block."""
    pairs: list[tuple[str, list[str]]] = []
    for line in block.text.splitlines():
        if line.startswith("$ "):
            pairs.append((line[2:].strip(), []))
        elif pairs:
            pairs[-1][1].append(line)
        elif line.strip():
            raise AssertionError(f"README.md line {block.line}: console block must start with a '$ ' command")
    return [(cmd, "\n".join(lines)) for cmd, lines in pairs]


# --- comparing output ---------------------------------------------------------------------------

def _tokens(line: str) -> list[str]:
    out, pos = [], 0
    for m in NUMBER.finditer(line):
        out += line[pos:m.start()].split() + [m.group()]
        pos = m.end()
    return out + line[pos:].split()


def _tolerance(shown: str) -> float | None:
    """Allowed deviation from a shown number; None for an integer (must be equal)."""
    mantissa, _, exponent = shown.lower().partition("e")
    if "." not in mantissa and not exponent:
        return None
    decimals = len(mantissa.partition(".")[2])
    last_digit = 10.0 ** (int(exponent or 0) - decimals)
    return max(REL_TOL * abs(float(shown)), last_digit)


def token_matches(expected: str, found: str) -> bool:
    """One token: numbers within tolerance (integers equal), other text equal."""
    if NUMBER.fullmatch(expected) and NUMBER.fullmatch(found):
        tol = _tolerance(expected)
        if tol is None:
            return _tolerance(found) is None and int(expected) == int(found)
        return math.isclose(float(found), float(expected), rel_tol=0.0, abs_tol=tol * (1 + 1e-9))
    return expected == found


def _sequence_matches(expected: list, found: list, item_matches) -> bool:
    """expected against found, an ELLIPSIS item of expected matching any run of found items."""

    @cache
    def match(i: int, j: int) -> bool:
        if i == len(expected):
            return j == len(found)
        if expected[i] == ELLIPSIS:
            return any(match(i + 1, k) for k in range(j, len(found) + 1))
        return j < len(found) and item_matches(expected[i], found[j]) and match(i + 1, j + 1)

    return match(0, 0)


def _is_wide(value: str, stderr: str) -> bool:
    return abs(float(stderr)) >= WIDE * abs(float(value))


def _pairs(tokens: list[str]) -> list:
    """Tokens with each undetermined ``value +- stderr`` (stderr >= WIDE * value) joined into one tuple."""
    out: list = []
    k = 0
    while k < len(tokens):
        window = tokens[k:k + 3]
        if (len(window) == 3 and window[1] in PLUS_MINUS and NUMBER.fullmatch(window[0]) and NUMBER.fullmatch(window[2])
                and _is_wide(window[0], window[2])):
            out.append((float(window[0]), float(window[2])))
            k += 3
        else:
            out.append(tokens[k])
            k += 1
    return out


def _item_matches(expected, found) -> bool:
    if isinstance(expected, tuple):
        # undetermined: the printed value inside the shown interval, and still undetermined
        return (isinstance(found, tuple) and abs(found[0] - expected[0]) <= expected[1] * (1 + 1e-9)
                and _is_wide(str(found[0]), str(found[1])))
    return not isinstance(found, tuple) and token_matches(expected, found)


def line_matches(expected: str, found: str) -> bool:
    return _sequence_matches(_pairs(_tokens(expected)), _pairs(_tokens(found)), _item_matches)


def output_matches(expected: str, found: str) -> bool:
    """Printed output ``found`` against the README's ``expected`` (the module docstring's rules)."""
    exp = [line.strip() for line in expected.splitlines() if line.strip()]
    got = [line.strip() for line in found.splitlines() if line.strip()]
    return _sequence_matches(exp, got, line_matches)


def _mismatch(where: str, expected: str, found: str) -> str:
    """The assertion message: the first shown line that no printed line matches, with the printed
    line most like it, then both outputs in full."""
    first = ""
    got = [ln.strip() for ln in found.splitlines() if ln.strip()]
    for line in (ln.strip() for ln in expected.splitlines() if ln.strip()):
        if line != ELLIPSIS and not any(line_matches(line, g) for g in got):
            near = difflib.get_close_matches(line, got, n=1, cutoff=0.0)
            first = f"first shown line not printed:\n  shown:   {line}\n  printed: {near[0] if near else '(nothing)'}\n"
            break
    return (f"{where}: printed output differs from what the page shows (decimals within {REL_TOL:.0%} or one unit "
            f"in the last digit, integers and text equal)\n{first}--- shown\n{expected}\n--- printed\n{found}")


# --- the pages --------------------------------------------------------------------------------------

def pages() -> list[Path]:
    """The README and every Markdown page of the documentation (not the build, not generated tables)."""
    docs = [p for p in sorted(DOCS.rglob("*.md")) if not {"_build", "_generated"} & set(p.relative_to(DOCS).parts)]
    return [README, *docs]


@dataclass(frozen=True)
class Example:
    """One runnable block: a python block with the text it shows, or one console command."""

    page: Path
    block: Block
    kind: str          # "python" or "console"
    command: str       # the python source, or the console command
    shown: str | None  # what it shows (None: a python block without a text block)
    slow: bool

    @property
    def where(self) -> str:
        name = self.page.relative_to(ROOT).as_posix()
        what = f": $ {self.command}" if self.kind == "console" else ""
        return f"{name} {self.kind} block at line {self.block.line}{what}"

    @property
    def session(self) -> str:
        """The scratch directory's key: one per README block, one per docs page."""
        return f"{self.page}:{self.block.line}" if self.page == README else str(self.page)


def page_examples(page: Path) -> list[Example]:
    blocks = readme_blocks(page.read_text(encoding="utf-8"))
    shown_after = {id(b): after for b, after in python_examples(blocks)}
    out: list[Example] = []
    slow_from_here = False
    for block in blocks:
        slow = bool(SLOW.search(block.text))
        if page != README:
            slow_from_here |= slow
            slow = slow_from_here
        if block.lang == "python":
            after = shown_after[id(block)]
            out.append(Example(page, block, "python", block.text, None if after is None else after.text, slow))
        elif block.lang == "console":
            for command, shown in console_commands(block):
                # a command is slow on its own merits in the README, where blocks do not share a directory
                own = slow if page != README else bool(SLOW.search(f"$ {command}")) or slow
                out.append(Example(page, block, "console", command, shown, own))
    return out


EXAMPLES = [e for page in pages() for e in page_examples(page)]


def _param(example: Example):
    return pytest.param(example, id=f"{example.page.name}:{example.block.line}"
                        + (f":{example.command.split()[1]}" if example.kind == "console" else ""),
                        marks=[pytest.mark.slow] if example.slow else [])


def _run_python(source: str, name: str, namespace: dict) -> str:
    buffer = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buffer):
        warnings.simplefilter("ignore")  # the paper's gains warn about eq. 47 by design
        exec(compile(source, name, "exec"), namespace)
    return buffer.getvalue()


def _shared_demo(out: str, shared_data) -> tuple[int, str, str]:
    """``identify demo --out OUT`` as the session's shared demo run made it (:meth:`datacache.SharedData.demo`:
    the same command, deterministic, its folder read-only): its files copied into OUT, its stdout with the
    shared folder's name written as OUT."""
    built = shared_data.demo()
    target = Path(out)
    target.mkdir(parents=True, exist_ok=True)
    for path in built.iterdir():
        if path.name not in ("notes.txt", "stdout.txt", "files.json"):
            (shutil.copytree if path.is_dir() else shutil.copy2)(path, target / path.name)
    first, _, printed = (built / "stdout.txt").read_text().partition("\n")
    return int(first.removeprefix("exit status ")), printed.replace(str(built), out), ""


def _run_command(command: str, shared_data=None) -> tuple[int, str, str]:
    """Exit status, stdout and stderr of a console command run in this process (``identify demo --out DIR``
    into a new folder: the session's shared demo run, with ``shared_data``)."""
    # wildcards expand as a shell's do: sorted matches, an argument without a match kept as written
    argv = [m for arg in shlex.split(command) for m in (sorted(glob.glob(arg)) if glob.has_magic(arg) else [])
            or [arg]]
    if (shared_data is not None and argv[0] in ("identify", "servopneu") and argv[1:3] == ["demo", "--out"]
            and len(argv) == 4 and not Path(argv[3]).exists()):
        return _shared_demo(argv[3], shared_data)
    if argv[0] in ("identify", "servopneu"):
        from servopneu.identify.cli import main
        argv = argv[1:]
    elif argv[:3] == ["python", "-m", "servopneu.datasets"]:
        from servopneu.datasets.dataset import main
        argv = argv[3:]
    else:
        raise AssertionError(f"console command {command!r}: only 'identify ...' and "
                             f"'python -m servopneu.datasets ...' run here")
    buffer, errors = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(errors):
        warnings.simplefilter("ignore")
        status = main(argv)
    return status, buffer.getvalue(), errors.getvalue()


def _run(example: Example, namespace: dict, shared_data=None) -> str:
    """Run one example (python in ``namespace``); returns what it printed. A console command must exit
    with status 0, or with status 2 where it shows its one-line error (then its stderr counts as printed)."""
    if example.kind == "python":
        return _run_python(example.command, example.where, namespace)
    status, printed, errors = _run_command(example.command, shared_data)
    if example.shown is not None and ERROR_LINE.search(example.shown):
        assert status == 2, f"{example.where}: exit status {status}, expected 2 (the block shows an error)"
        return printed + errors
    assert status == 0, f"{example.where}: exit status {status}"
    return printed


def _interrupted(example: Example) -> bool:
    return example.shown is not None and bool(INTERRUPT.search(example.shown))


@pytest.fixture(scope="module")
def sessions():
    """Per session (see :attr:`Example.session`): its scratch directory and its Python namespace."""
    return {}


def test_every_page_is_found_and_the_readme_has_examples():
    assert len([e for e in EXAMPLES if e.page == README and e.kind == "python"]) >= 1
    assert len(pages()) > 10


def is_tutorial(example: Example) -> bool:
    """A tutorial's example: run by tests/test_docs_tutorials.py, a module of its own so that pytest-xdist
    (one module per worker) runs the tutorials beside the other pages."""
    return example.page.parent.name == "tutorials"


@pytest.mark.parametrize("example", [_param(e) for e in EXAMPLES if not is_tutorial(e)])
def test_example_prints_what_the_page_shows(example, sessions, tmp_path_factory, monkeypatch, shared_data):
    check_example(example, sessions, tmp_path_factory, monkeypatch, shared_data)


def check_example(example: Example, sessions: dict, tmp_path_factory, monkeypatch, shared_data=None) -> None:
    """Run ``example`` in its page's session (the page's earlier examples first when it runs alone) and
    compare what it printed with what the page shows. ``identify demo --out DIR`` is the session's shared
    demo run (the same command, run once: tests/identify/test_demo.py checks it against its truth)."""
    if example.session not in sessions:
        sessions[example.session] = (tmp_path_factory.mktemp("example"), {"__name__": "__docs_example__"})
        monkeypatch.chdir(sessions[example.session][0])
        # run alone (-k): the session's earlier examples first, as the reader would have
        for earlier in EXAMPLES[:EXAMPLES.index(example)]:
            if earlier.session == example.session and not _interrupted(earlier):
                _run(earlier, sessions[example.session][1], shared_data)
    folder, namespace = sessions[example.session]
    monkeypatch.chdir(folder)
    if _interrupted(example):
        pytest.skip(f"{example.where} shows a Ctrl-C, which is not reproduced here")
    printed = _run(example, namespace, shared_data)
    if example.shown is None:
        assert not printed.strip(), (f"{example.where} prints, but no ```text block follows it; add after the block:\n"
                                     f"```text\n{printed}```")
    else:
        assert output_matches(example.shown, printed), _mismatch(example.where, example.shown, printed)


# --- the comparison itself: it must fail when a printed number drifts -----------------------------

@pytest.mark.parametrize("shown, printed, same", [
    ("RMS error, second cycle: 1.29 mm", "RMS error, second cycle: 1.29 mm", True),
    ("RMS error, second cycle: 1.29 mm", "RMS error, second cycle:   1.30 mm", True),   # one unit, last digit
    ("RMS error, second cycle: 1.29 mm", "RMS error, second cycle: 1.31 mm", False),   # 1.6 %, 2 units
    ("tracking error RMS 86.10 mm", "tracking error RMS 86.95 mm", True),              # 0.99 %
    ("tracking error RMS 86.10 mm", "tracking error RMS 87.00 mm", False),             # 1.05 %
    ("y 0.000005", "y 0.000006", True),
    ("y 0.000005", "y 0.000007", False),
    ("tracking 0.001 8000", "tracking 0.001 8001", False),                            # integers are exact
    ("tracking 0.001 8000", "motion 0.001 8000", False),
    ("p 3.5e+05 Pa", "p 3.52e+05 Pa", True),
    ("p 3.5e+05 Pa", "p 3.7e+05 Pa", False),                                          # 2 units
    ("a\n...\nz 1", "a\nb 2\nc 3\nz 1", True),
    ("a\n...\nz 1", "a\nz 1", True),
    ("a\n...\nz 1", "a\nb\nz 2", False),
    ("seed 0, ... s", "seed 0, 4.8 s", True),
    ("seed 0, ... s", "seed 1, 4.8 s", False),
    ("one\ntwo", "one", False),
    # undetermined values (stderr >= half the value): compared by interval
    ("vs 54.837 +- 50.4 mm/s", "vs 62.5 +- 106 mm/s", True),
    ("vs 54.837 +- 50.4 mm/s", "vs 105.0 +- 80 mm/s", True),
    ("vs 54.837 +- 50.4 mm/s", "vs 106.0 +- 80 mm/s", False),       # outside the shown interval
    ("vs 54.837 +- 50.4 mm/s", "vs 54.837 +- 5.0 mm/s", False),     # the printed value is determined
    ("vs 10.2 +- 0.7 mm/s", "vs 10.9 +- 0.7 mm/s", False),          # determined: digits at 1 %
    ("Fs 43.334 ± 43.7 N", "Fs 80 ± 90 N", True),
])
def test_output_comparison(shown, printed, same):
    assert output_matches(shown, printed) is same


def test_blocks_pair_python_with_the_text_after_it():
    text = "x\n```python\nprint(1)\n```\n\n```text\n1\n```\n```python\npass\n```\n```bash\nls\n```\n"
    (a, shown), (b, none) = python_examples(readme_blocks(text))
    assert (a.text, a.line, shown.text, b.text, none) == ("print(1)\n", 2, "1\n", "pass\n", None)
    assert console_commands(Block("console", "$ identify --help\nusage\n$ identify x\n", 1)) == \
        [("identify --help", "usage"), ("identify x", "")]


def test_shown_errors_and_interrupts_are_recognised():
    shown = "identify: error: argument --jobs: expected a whole number (see 'identify friction --help')"
    assert ERROR_LINE.search(shown) and ERROR_LINE.search("servopneu: error: x") and not ERROR_LINE.search("no error: x")
    assert INTERRUPT.search("friction: ...\n^Cidentify: interrupted; bundle.json unchanged")
    assert not INTERRUPT.search("friction: 2 starts ^C")
