"""The README's examples run as written (in a scratch directory) and print what the README shows.

Convention for README examples (the lead and every helper follow it when adding one):

- A ```` ```python ```` block that prints must be followed directly (blank lines aside) by a
  ```` ```text ```` block holding what it prints. A python block that prints and shows no output
  fails here, with the output to paste.
- A ```` ```console ```` block holds commands, each on a line starting with ``$ ``, each followed by
  what it prints; the commands it may run are ``identify ...`` and ``python -m servopneu.datasets ...``
  (run in-process, in a scratch directory; ``*`` and ``?`` expand as in a shell). Other blocks (```` ```bash ````, plain ```` ``` ````) are
  not run.
- Expected and printed output are compared line by line, blank lines and spacing ignored, token by
  token: a number with a decimal point or an exponent may differ by ``REL_TOL`` (1 %) of the shown
  value or by one unit in its last shown digit, whichever is larger (``1.29`` accepts 1.28 to 1.30,
  ``86.10`` accepts 85.24 to 86.96); an integer (a count, an index) must be equal; any other text must
  be equal. A line ``...`` stands for any number of lines (none included); a token ``...`` within a
  line stands for any number of tokens of that line (a wall time: ``seed 0, ... s``).
"""

from __future__ import annotations

import contextlib
import difflib
import glob
import io
import math
import re
import shlex
import warnings
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
#: relative tolerance of a shown decimal number (see the module docstring)
REL_TOL = 0.01
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", flags=re.S | re.M)
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?![\w.])")
ELLIPSIS = "..."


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


def line_matches(expected: str, found: str) -> bool:
    return _sequence_matches(_tokens(expected), _tokens(found), token_matches)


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
    return (f"{where}: printed output differs from the README (decimals within {REL_TOL:.0%} or one unit "
            f"in the last digit, integers and text equal)\n{first}--- shown\n{expected}\n--- printed\n{found}")


# --- the README ----------------------------------------------------------------------------------

BLOCKS = readme_blocks(README.read_text(encoding="utf-8"))
EXAMPLES = python_examples(BLOCKS)
CONSOLE = [(block, cmd, out) for block in BLOCKS if block.lang == "console" for cmd, out in console_commands(block)]


def _run_python(source: str, name: str) -> str:
    buffer = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buffer):
        warnings.simplefilter("ignore")  # the paper's gains warn about eq. 47 by design
        exec(compile(source, name, "exec"), {"__name__": "__readme__"})
    return buffer.getvalue()


def test_readme_has_python_examples():
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_readme_example_prints_what_the_readme_shows(index, tmp_path, monkeypatch):
    block, shown = EXAMPLES[index]
    monkeypatch.chdir(tmp_path)
    where = f"README.md python block at line {block.line}"
    printed = _run_python(block.text, where)
    if shown is None:
        assert not printed.strip(), (f"{where} prints, but no ```text block follows it; add after the block:\n"
                                     f"```text\n{printed}```")
    else:
        assert output_matches(shown.text, printed), _mismatch(where, shown.text, printed)


def _run_command(command: str) -> tuple[int, str]:
    # wildcards expand as a shell's do: sorted matches, an argument without a match kept as written
    argv = [m for arg in shlex.split(command) for m in (sorted(glob.glob(arg)) if glob.has_magic(arg) else [])
            or [arg]]
    if argv[0] == "identify":
        from servopneu.identify.cli import main
        argv = argv[1:]
    elif argv[:3] == ["python", "-m", "servopneu.datasets"]:
        from servopneu.datasets.dataset import main
        argv = argv[3:]
    else:
        raise AssertionError(f"console command {command!r}: only 'identify ...' and "
                             f"'python -m servopneu.datasets ...' run here")
    buffer = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buffer):
        warnings.simplefilter("ignore")
        status = main(argv)
    return status, buffer.getvalue()


@pytest.fixture(scope="module")
def block_dirs(tmp_path_factory):
    """One working directory per console block: a block's commands run in order, like a shell
    session (a later command reads what an earlier one wrote)."""
    return {}


@pytest.mark.parametrize("index", range(len(CONSOLE)))
def test_readme_command_prints_what_the_readme_shows(index, block_dirs, tmp_path_factory, monkeypatch):
    block, command, shown = CONSOLE[index]
    if block.line not in block_dirs:
        block_dirs[block.line] = tmp_path_factory.mktemp(f"console-{block.line}")
        monkeypatch.chdir(block_dirs[block.line])
        # run alone (-k): the block's earlier commands first, as the reader would have
        for earlier in [c for b, c, _ in CONSOLE[:index] if b is block]:
            assert _run_command(earlier)[0] == 0, f"README.md console block at line {block.line}: $ {earlier}"
    monkeypatch.chdir(block_dirs[block.line])
    status, printed = _run_command(command)
    where = f"README.md console block at line {block.line}: $ {command}"
    assert status == 0, f"{where}: exit status {status}"
    assert output_matches(shown, printed), _mismatch(where, shown, printed)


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
])
def test_output_comparison(shown, printed, same):
    assert output_matches(shown, printed) is same


def test_blocks_pair_python_with_the_text_after_it():
    text = "x\n```python\nprint(1)\n```\n\n```text\n1\n```\n```python\npass\n```\n```bash\nls\n```\n"
    (a, shown), (b, none) = python_examples(readme_blocks(text))
    assert (a.text, a.line, shown.text, b.text, none) == ("print(1)\n", 2, "1\n", "pass\n", None)
    assert console_commands(Block("console", "$ identify --help\nusage\n$ identify x\n", 1)) == \
        [("identify --help", "usage"), ("identify x", "")]
