"""The architecture as docs/architecture.md states it, checked: the packages import only down their
layers and no module imports itself round a cycle; every fact named there has one home; every reference
in the repository leads to something in it."""

from __future__ import annotations

import ast
import importlib
import re
import subprocess
import tokenize
from collections import defaultdict
from pathlib import Path

from tests import ROOT

PACKAGES = ("mavdialect", "autopilot", "harness", "sim", "firmware_model", "groundstation", "quadsitl")
# what each package may import (docs/architecture.md, "Packages"); everything may import the standard
# library and the third-party dependencies
MAY_IMPORT = {
    "mavdialect": set(),
    "autopilot": set(),
    "harness": {"mavdialect"},
    "sim": {"harness", "mavdialect"},
    "firmware_model": {"autopilot", "harness", "mavdialect"},
    "groundstation": {"harness", "mavdialect"},
    "quadsitl": {"mavdialect", "autopilot", "harness", "sim", "firmware_model", "groundstation"},
}
GENERATED = {"mavdialect.quadsitl"}  # mavgen's output
# inside a package, its rooms (docs/architecture.md, "Rooms"): which rooms of the same package each may
# import. The chip is below the firmware, the firmware below the host; a device on the chip's pins is
# neither. Every module of firmware_model lives in one of its rooms.
ROOMS = {
    "firmware_model.chip": set(),
    "firmware_model.devices": set(),
    "firmware_model.app": {"firmware_model.chip"},
    "firmware_model.host": {"firmware_model.chip", "firmware_model.devices", "firmware_model.app"},
    "quadsitl.engines": set(),
    "quadsitl.sweeps": {"quadsitl.engines"},
    "quadsitl.studies": {"quadsitl.engines", "quadsitl.sweeps"},
    "quadsitl.launch": {"quadsitl.engines"},
}
# what the chip may import from outside firmware_model: the board's wiring, nothing of the controller
# (autopilot) or of MAVLink, which are the firmware's
CHIP_OUTSIDE = {"harness.frames"}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


def _imports() -> dict[str, set[str]]:
    """Module -> the project's modules it imports, at the top or inside a function."""
    mods = _modules()
    graph: dict[str, set[str]] = defaultdict(set)
    for name, f in mods.items():
        if name in GENERATED:
            continue
        for node in ast.walk(ast.parse(f.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            graph[name] |= {t for t in targets if t in mods and t != name}
    return graph


def test_no_module_imports_itself_round_a_cycle() -> None:
    graph = _imports()
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append([*path[path.index(n):], n] if n in path else [m, n])
            elif n not in state:
                visit(n, [*path, n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_packages_import_only_down_their_layers() -> None:
    def pkg(m: str) -> str:
        return m.split(".")[0]

    wrong = sorted({(m, n) for m, ns in _imports().items() for n in ns
                    if pkg(n) != pkg(m) and pkg(n) not in MAY_IMPORT[pkg(m)]})
    assert not wrong, "imports across the layers: " + ", ".join(f"{m} -> {n}" for m, n in wrong)


def _room(m: str) -> str | None:
    return next((r for r in ROOMS if m == r or m.startswith(r + ".")), None)


def test_the_rooms_import_only_down_their_layers() -> None:
    """The chip imports nothing of the firmware or the host, the firmware nothing of the host; the same
    for the command's rooms (the engines know nothing of sweeps, studies or the launcher)."""
    wrong = []
    for m, ns in _imports().items():
        room = _room(m)
        for n in ns:
            other = _room(n)
            if room is not None and other is not None and other != room and other.split(".")[0] == \
                    room.split(".")[0] and other not in ROOMS[room]:
                wrong.append(f"{m} -> {n}")
            if room == "firmware_model.chip" and not n.startswith("firmware_model.") and not any(
                    n == c or n.startswith(c + ".") for c in CHIP_OUTSIDE):
                wrong.append(f"{m} -> {n} (the chip)")
    assert not wrong, "imports across the rooms: " + ", ".join(sorted(wrong))


def test_every_firmware_module_lives_in_a_room() -> None:
    homeless = [m for m in _modules() if m.startswith("firmware_model.") and _room(m) is None]
    assert not homeless, homeless


MAX_LINES = 600
# the two files a reader meets whole: mavgen's output, and the fixed-point port, which follows the float
# controller kernel by kernel (so that the two can be compared step by step)
LONG_ALLOWED = {"mavdialect/quadsitl.py", "firmware_model/app/controller_fx.py"}


def test_no_product_file_does_several_jobs_in_over_600_lines() -> None:
    long = {f"{f.relative_to(ROOT)}: {n}" for f in _tracked(".py") if f.relative_to(ROOT).parts[0] in PACKAGES
            and f.relative_to(ROOT).as_posix() not in LONG_ALLOWED
            and (n := len(f.read_text().splitlines())) > MAX_LINES}
    assert not long, sorted(long)


def test_no_private_name_is_imported_from_another_module() -> None:
    """Tests and benchmarks included: what one module imports of another is its public surface."""
    files = [f for f in _tracked(".py") if f.relative_to(ROOT).parts[0] in (*PACKAGES, "tests", "benchmarks")]
    bad = []
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                bad += [f"{f.relative_to(ROOT)}: {node.module}.{a.name}" for a in node.names
                        if a.name.startswith("_") and not a.name.startswith("__")]
    assert not bad, bad


def _tracked(*suffixes: str) -> list[Path]:
    """The repository's files with these endings, but mavgen's output and this file (which has to name
    the patterns it looks for)."""
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    skip = {"mavdialect/quadsitl.py", Path(__file__).resolve().relative_to(ROOT).as_posix()}
    return [ROOT / p for p in out.split() if p.endswith(suffixes) and p not in skip]


def _grep(pattern: str, files: list[Path]) -> list[str]:
    rx = re.compile(pattern)
    return [f"{f.relative_to(ROOT)}:{k}: {line.strip()}" for f in files
            for k, line in enumerate(f.read_text().splitlines(), 1) if rx.search(line)]


TEXT = (".py", ".md", ".toml", ".xml", ".gcs", ".txt", ".cfg", ".json", "run")


def test_nothing_points_outside_the_repository() -> None:
    """The project explains itself: no design.md or equations.md (the first sketches, outside it), no
    "issue N" (the tracker is not in the repository either)."""
    hits = _grep(r"design\.md|equations\.md|\bissues? \d+\b", _tracked(*TEXT))
    assert not hits, hits


def test_no_commit_or_issue_is_cited_outside_the_changelog() -> None:
    """History lives in CHANGELOG.md and the commit messages: no comment, docstring or doc names a commit
    id (seven to twelve hex digits, letters and digits both) or an issue, even across a line break."""
    commit = re.compile(r"(?<![\w#./-])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,12}(?![\w/.-])")
    issue = re.compile(r"\bissues?\s+\d+", re.I)
    hits = [f"{f.relative_to(ROOT)}: {m.group(0)}" for f in _tracked(*TEXT) if f.name != "CHANGELOG.md"
            for rx in (commit, issue) for m in rx.finditer(_prose(f))]
    assert not hits, hits


def test_the_controllers_are_reached_only_through_their_law() -> None:
    assert not _grep(r"\bfw\.(fx|fl)\b|\.fx\.|\.fl\.", _tracked(".py"))


def test_the_bus_clock_and_the_mavlink_identities_are_defined_once() -> None:
    code = _tracked(".py")
    clock = _grep(r"40_?000_?000|\b40(\.0)?e6|[^.\d]4(\.0)?e7|40 ?\* ?10 ?\*\* ?6", code)
    assert [h.split(":")[0] for h in clock] == ["firmware_model/chip/mcu.py"], clock
    ids = _grep(r"\b255, ?190\b|_message\(\s*1, ?(1|25)\b|(target=|== ?)\(1, ?(1|25)\)"
                r"|\b(src|source_)(System|Component|system|component)=\d|\btarget_(system|component)=\d"
                r"|--source-system=\d", code)
    assert not ids, ids
    assert [h.split(":")[0] for h in _grep(r"= Peer\(", code)] == ["mavdialect/wire.py"] * 4


def test_no_lazy_attributes_and_no_dispatch_on_names() -> None:
    """An attribute exists from __init__ on, and a handler is called by a table that names it."""
    code = [f for f in _tracked(".py") if f.relative_to(ROOT).parts[0] in PACKAGES]
    assert not _grep(r"getattr\(self, ?f?[\"']|hasattr\(self,", code)


def test_the_facts_two_layers_share_agree() -> None:
    """Where the layering keeps a fact in two places, they are checked equal here."""
    from autopilot.law import MEASURED
    from autopilot.params import ADAPT_LAWS
    from mavdialect.wire import ADAPT_CODES
    from sim.plant import STATE_NAMES

    assert STATE_NAMES == MEASURED  # the ideal engine hands the plant's state to the controller as is
    assert tuple(ADAPT_CODES) == ADAPT_LAWS  # the update laws' names on the wire and in the controller


def test_ci_runs_the_readme_s_test_command() -> None:
    readme = (ROOT / "README.md").read_text().split("```sh\n", 1)[1].split("```", 1)[0].splitlines()
    assert len(readme) == 2 and readme[1].endswith("python3 -m pytest")
    assert readme[1] in (ROOT / ".ci" / "run").read_text().splitlines()


_PATH = re.compile(r"(?<![\w/.])((?:docs|tests|examples|benchmarks|\.ci|" + "|".join(PACKAGES)
                   + r")/[A-Za-z0-9_./*-]*[A-Za-z0-9_*])")
_DOTTED = re.compile(r"(?<![\w/.])((?:" + "|".join(PACKAGES) + r")(?:\.[A-Za-z_]\w*)+)")
_FILE_SUFFIXES = {"py", "md", "xml", "toml", "json", "csv", "tlog", "png", "gcs", "log", "bin", "txt"}


def _resolves(dotted: str) -> bool:
    """package.module[.attribute...] names something that exists."""
    parts = dotted.split(".")
    if parts[-1] in _FILE_SUFFIXES:  # a file name such as quadsitl.xml
        return True
    for k in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if not hasattr(obj, attr):
                ann = getattr(obj, "__annotations__", {})  # a dataclass field, a protocol member
                if attr not in ann and attr not in getattr(obj, "__dataclass_fields__", {}):
                    return False
                return True
            obj = getattr(obj, attr)
        return True
    return False


def _prose(f: Path) -> str:
    """What a person reads in a file: a Python file's comments and strings, any other file whole."""
    if f.suffix != ".py":
        return f.read_text()
    with f.open() as fh:
        return "\n".join(t.string for t in tokenize.generate_tokens(fh.readline)
                         if t.type in (tokenize.COMMENT, tokenize.STRING))


def test_every_reference_leads_to_a_file_or_name_that_exists() -> None:
    missing = []
    for f in _tracked(*TEXT):
        text = _prose(f)
        for ref in _PATH.findall(text):
            ref = ref.rstrip(".")
            if "*" in ref or (ROOT / ref).exists() or (ROOT / f"{ref}.py").exists():
                continue
            missing.append(f"{f.relative_to(ROOT)}: {ref}")
        if f.suffix in (".py", ".md"):
            missing += [f"{f.relative_to(ROOT)}: {d}" for d in _DOTTED.findall(text) if not _resolves(d)]
    assert not missing, missing
