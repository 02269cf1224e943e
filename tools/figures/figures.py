#!/usr/bin/env python3
"""Figures in the docs come from committed records, never from a keyboard (issue 23).

`docs/figures.toml` defines every figure:

    [fig."pocl.e2e.dragon_100"]
    record = "docs/results/pocl-2026-12-16/e2e-current/dragon437k_n100.txt"
    regex = 'median ratio ([0-9.]+)'   # first group of a text record, or
    json = "rows[mesh=dragon].ratio"   # a path into a JSON record
    reduce = "max"                     # optional, regex: first (default), max or min match
    scale = 1000                       # optional: multiply before formatting (s -> ms)
    format = "{:.1f}×"                 # Python str.format applied to the number
    noise = 0.3                        # optional: relative tolerance of `compare`

and a short allowlist of numbers that are not measurements (thesis figures, constants):

    [[allow]]
    text = "1.6 ms alone"              # an exact substring of a doc
    reason = "the thesis' GTX 970 figure"

The text carries `<!-- fig:ID -->VALUE<!-- /fig -->`. Commands:

    figures.py fill      write every marker's VALUE from its record
    figures.py check     exit 1 if a VALUE differs from its record, an ID or record is
                         unknown, or a number with a unit stands outside a marker
    figures.py compare --fresh DIR
                         compare the records regenerated under DIR (same relative paths)
                         with the committed ones, within each figure's `noise`

Provenance: each record has a README.md in its folder (or a folder above it, up to
docs/results/) with the lines `commit: <hash>` and `measures: <path> <path> …` (the code
the record measures). When a commit after the record's touched those paths, the record is
stale, and the filled value says so: "VALUE (measured at abc1234, before def5678)", def5678
being the first such commit (so the note does not change as later commits land). A table
may carry the note once: a figure with `provenance = true` fills as "measured at abc1234" (or
the stale note), and its cells set `stale_in = "THAT.ID"` (checked: same file, same record
provenance).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

MARKER = re.compile(r"<!-- fig:([A-Za-z0-9_.\-]+) -->(.*?)<!-- /fig -->", re.S)
# A number (optionally a range a–b) followed by a unit. `×`/`x` must not be followed by a
# digit (1920×1080 and 128 × 128 are sizes, not ratios).
NUMBER = r"(?<![\w.])[-−]?\d[\d,]*(?:\.\d+)?(?:[eE][-−+]?\d+)?"
UNIT = (
    r"(?:GB/s|TB/s|MB/s|GiB|MiB|MB|GB|KB|fps|FLIP|rad|ms|µs|us|ns|min|s|%"
    r"|× diagonal|x diagonal|of the diagonal|(?:×|x)(?!\w)(?!\s?\d))"
)
MEASURED = re.compile(
    NUMBER + r"(?:\s?[–-]\s?" + NUMBER[len(r"(?<![\w.])") :] + r")?\s?" + UNIT + r"(?![\w/])"
)
# `FLIP 0.244`: the unit before the number.
FLIP_BEFORE = re.compile(r"FLIP[ :=]+\d[\d.]*")
PROVENANCE_COMMIT = re.compile(r"^\s*[-*]?\s*commit:\s*`?([0-9a-f]{7,40})`?", re.M)
PROVENANCE_MEASURES = re.compile(r"^\s*[-*]?\s*measures:\s*(.+)$", re.M)
PLACEHOLDER = "\u27e6fig\u27e7"


class FigureError(Exception):
    """A figure whose value cannot be read from its record."""


@dataclass
class Provenance:
    """Where a record came from: the commit it was measured at and the code it measures."""

    commit: str | None
    measures: list[str]


def repo_root() -> Path:
    return Path(__file__).resolve().parents[2]


def load_config(root: Path) -> dict:
    path = root / "docs" / "figures.toml"
    with path.open("rb") as f:
        return tomllib.load(f)


def doc_files(root: Path) -> list[Path]:
    docs = sorted((root / "docs").glob("*.md"))
    return [root / "README.md", *docs]


def json_path(data, path: str):
    """`a.b[0].c`, `rows[mesh=dragon,label=ring].ms`: keys, indices and key=value selectors
    (the first element matching all of them)."""
    tokens = re.findall(r"[^.\[\]]+|\[[^\]]*\]", path)
    cur = data
    for tok in tokens:
        if tok.startswith("["):
            inner = tok[1:-1]
            if "=" in inner:
                conds = [c.split("=", 1) for c in re.split(r",(?=\s*\w+=)", inner)]
                matches = [
                    x
                    for x in (cur if isinstance(cur, list) else [])
                    if isinstance(x, dict) and all(str(x.get(k.strip())) == v for k, v in conds)
                ]
                if not matches:
                    raise FigureError(f"no element with {inner} at '{path}'")
                cur = matches[0]
            else:
                idx = int(inner)
                if not isinstance(cur, list) or not -len(cur) <= idx < len(cur):
                    raise FigureError(f"index [{idx}] out of range at '{path}'")
                cur = cur[idx]
        else:
            if not isinstance(cur, dict) or tok not in cur:
                raise FigureError(f"no key '{tok}' at '{path}'")
            cur = cur[tok]
    return cur


def read_number(root: Path, fid: str, spec: dict) -> float:
    record = spec.get("record")
    if not record:
        raise FigureError(f"fig '{fid}' names no record")
    path = root / record
    if not path.is_file():
        raise FigureError(f"fig '{fid}': record {record} is missing")
    text = path.read_text(encoding="utf-8", errors="replace")
    if "json" in spec:
        try:
            value = json_path(json.loads(text), spec["json"])
        except json.JSONDecodeError as e:
            raise FigureError(f"fig '{fid}': {record} is not JSON ({e})") from e
    elif "regex" in spec:
        found = [m.group(1) for m in re.finditer(spec["regex"], text, re.M)]
        if not found:
            raise FigureError(f"fig '{fid}': regex {spec['regex']!r} matches nothing in {record}")
        reduce = spec.get("reduce", "first")
        if reduce == "first":
            value = found[0]
        elif reduce in ("max", "min"):
            nums = [float(x.replace("−", "-").replace(",", "")) for x in found]
            value = max(nums) if reduce == "max" else min(nums)
        else:
            raise FigureError(f"fig '{fid}': reduce must be first, max or min, not {reduce!r}")
    else:
        raise FigureError(f"fig '{fid}' has neither json nor regex")
    try:
        number = float(str(value).replace("−", "-").replace(",", ""))
    except ValueError as e:
        raise FigureError(f"fig '{fid}': value {value!r} in {record} is not a number") from e
    if not math.isfinite(number):
        raise FigureError(f"fig '{fid}': value {value!r} in {record} is not finite")
    return number * float(spec.get("scale", 1))


def provenance(root: Path, record: str) -> Provenance:
    """The nearest README.md above the record with a `commit:` line."""
    folder = (root / record).parent
    stop = (root / "docs" / "results").resolve()
    while True:
        readme = folder / "README.md"
        if readme.is_file():
            text = readme.read_text(encoding="utf-8", errors="replace")
            c = PROVENANCE_COMMIT.search(text)
            if c:
                m = PROVENANCE_MEASURES.search(text)
                measures = m.group(1).replace("`", "").split() if m else []
                return Provenance(c.group(1), measures)
        if folder.resolve() == stop or folder.resolve() == root.resolve():
            return Provenance(None, [])
        folder = folder.parent


def git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, check=False
        )
    except OSError:
        return None
    return out.stdout.strip() if out.returncode == 0 else None


class Staleness:
    """Record commit vs the commits after it touching the paths it measures; cached per record."""

    def __init__(self, root: Path):
        self.root = root
        self.cache: dict[str, str | None | bool] = {}

    def note(self, record: str) -> str | None | bool:
        """None: fresh. str: the stale note. False: unknown (no git or commit not in history)."""
        if record in self.cache:
            return self.cache[record]
        prov = provenance(self.root, record)
        result: str | None | bool = None
        if prov.commit and prov.measures:
            if git(self.root, "cat-file", "-e", prov.commit + "^{commit}") is None:
                result = False
            else:
                # The first commit after the record that changed what it measures: the note
                # stays the same as later commits land, until the record is made again.
                after = git(
                    self.root,
                    "rev-list",
                    "--reverse",
                    "--topo-order",
                    f"{prov.commit}..HEAD",
                    "--",
                    *prov.measures,
                )
                if after is None:
                    result = False
                elif after:
                    first = after.split()[0][:7]
                    result = f"measured at {prov.commit[:7]}, before {first}"
        self.cache[record] = result
        return result


def expected(root: Path, figs: dict, fid: str, stale: Staleness) -> tuple[str, bool]:
    """The filled value of a figure and whether its staleness could be decided.

    A `provenance = true` figure is the note itself ("measured at abc1234[, before …]"), for
    a table whose cells name it in `stale_in` instead of each carrying the note.
    """
    spec = figs[fid]
    if not spec.get("record"):
        raise FigureError(f"fig '{fid}' names no record")
    if spec.get("provenance"):
        prov = provenance(root, spec["record"])
        if not prov.commit:
            raise FigureError(f"fig '{fid}': no README.md with a `commit:` line above {spec['record']}")
        note = stale.note(spec["record"])
        text = note if isinstance(note, str) else f"measured at {prov.commit[:7]}"
        return text, note is not False
    value = spec.get("format", "{}").format(read_number(root, fid, spec))
    value = re.sub(r"e([+-]?)0*(\d)", lambda m: "e" + m.group(1).replace("+", "") + m.group(2), value)
    if "stale_in" in spec:
        return value, True
    note = stale.note(spec["record"])
    if isinstance(note, str):
        return f"{value} ({note})", True
    return value, note is not False


def stale_in_problem(root: Path, figs: dict, fid: str, doc_ids: set[str]) -> str | None:
    """A cell that leaves its stale note to a provenance figure needs it in the same doc."""
    spec = figs[fid]
    target = spec.get("stale_in")
    if target is None:
        return None
    tspec = figs.get(target)
    if tspec is None or not tspec.get("provenance"):
        return f"fig '{fid}': stale_in '{target}' is not a provenance figure"
    if target not in doc_ids:
        return f"fig '{fid}': its provenance figure '{target}' is not in the same file"
    if provenance(root, tspec["record"]) != provenance(root, spec["record"]):
        return f"fig '{fid}': '{target}' speaks for another record's provenance"
    return None


def line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def unmarked_numbers(text: str, allow: list[dict], used: set[int]) -> list[tuple[int, str]]:
    """(position, text) of every number with a unit outside a marker and the allowlist."""
    masked = MARKER.sub(lambda m: PLACEHOLDER + " " * (len(m.group(0)) - len(PLACEHOLDER)), text)
    for i, entry in enumerate(allow):
        needle = entry["text"]
        start = 0
        while (k := masked.find(needle, start)) >= 0:
            used.add(i)
            masked = masked[:k] + " " * len(needle) + masked[k + len(needle) :]
            start = k + len(needle)
    found = [(m.start(), m.group(0)) for m in MEASURED.finditer(masked)]
    found += [(m.start(), m.group(0)) for m in FLIP_BEFORE.finditer(masked)]
    return sorted(found)


def fill(root: Path) -> int:
    cfg = load_config(root)
    figs = cfg.get("fig", {})
    stale = Staleness(root)
    errors = 0
    for doc in doc_files(root):
        text = doc.read_text(encoding="utf-8")

        def sub(m: re.Match) -> str:
            nonlocal errors
            fid = m.group(1)
            if fid not in figs:
                print(f"{doc.relative_to(root)}:{line_of(text, m.start())}: unknown fig '{fid}'")
                errors += 1
                return m.group(0)
            try:
                value, _ = expected(root, figs, fid, stale)
            except FigureError as e:
                print(f"{doc.relative_to(root)}:{line_of(text, m.start())}: {e}")
                errors += 1
                return m.group(0)
            return f"<!-- fig:{fid} -->{value}<!-- /fig -->"

        new = MARKER.sub(sub, text)
        if new != text:
            doc.write_text(new, encoding="utf-8")
            print(f"filled {doc.relative_to(root)}")
    return 1 if errors else 0


def check(root: Path) -> int:
    cfg = load_config(root)
    figs = cfg.get("fig", {})
    allow = cfg.get("allow", [])
    stale = Staleness(root)
    problems: list[str] = []
    stale_figs: set[str] = set()
    used: set[int] = set()
    for i, entry in enumerate(allow):
        if not entry.get("text") or not entry.get("reason"):
            problems.append(f"docs/figures.toml: allow entry {i} needs `text` and `reason`")
    allow = [a for a in allow if a.get("text")]
    for doc in doc_files(root):
        rel = doc.relative_to(root)
        text = doc.read_text(encoding="utf-8")
        doc_ids = {m.group(1) for m in MARKER.finditer(text)}
        for m in MARKER.finditer(text):
            fid, have = m.group(1), m.group(2)
            where = f"{rel}:{line_of(text, m.start())}"
            if fid not in figs:
                problems.append(f"{where}: unknown fig '{fid}' (define it in docs/figures.toml)")
                continue
            if p := stale_in_problem(root, figs, fid, doc_ids):
                problems.append(f"{where}: {p}")
            try:
                want, decided = expected(root, figs, fid, stale)
            except FigureError as e:
                problems.append(f"{where}: {e}")
                continue
            if ", before " in want:
                stale_figs.add(fid)
            # Without git history the stale note cannot be decided: compare the value only.
            shown = have
            if not decided:
                have = have.split(" (measured at ")[0].split(", before ")[0]
                want = want.split(", before ")[0]
            if have != want:
                problems.append(
                    f"{where}: fig '{fid}' reads '{shown}' but its record gives '{want}' "
                    "(run `make figures`)"
                )
        for pos, num in unmarked_numbers(text, allow, used):
            problems.append(
                f"{rel}:{line_of(text, pos)}: '{num}' is a number with a unit outside a "
                "fig marker (give it a record and a marker, remove it, or allowlist a constant)"
            )
    for i, entry in enumerate(allow):
        if i not in used:
            problems.append(
                f"docs/figures.toml: allow entry {entry['text']!r} matches no doc (remove it)"
            )
    for p in problems:
        print(p)
    for fid in sorted(stale_figs):
        print(f"note: fig '{fid}' is stale ({stale.note(figs[fid]['record'])})")
    if problems:
        print(f"figures-check: {len(problems)} problem(s)")
        return 1
    print(f"figures-check: ok ({len(figs)} figures, {len(stale_figs)} stale)")
    return 0


def compare(root: Path, fresh: Path) -> int:
    """Figures with a `noise` whose record was regenerated under `fresh`: within noise?"""
    cfg = load_config(root)
    figs = cfg.get("fig", {})
    bad = compared = 0
    for fid, spec in sorted(figs.items()):
        if "noise" not in spec or not (fresh / spec["record"]).is_file():
            continue
        try:
            old = read_number(root, fid, spec)
            new = read_number(fresh, fid, spec)
        except FigureError as e:
            print(f"{fid}: {e}")
            bad += 1
            continue
        compared += 1
        noise = float(spec["noise"])
        rel = abs(new - old) / max(abs(old), 1e-300)
        ok = rel <= noise
        print(f"{'ok ' if ok else 'BAD'} {fid}: committed {old:.6g}, now {new:.6g} "
              f"({rel:.1%} off, noise {noise:.0%})")
        bad += not ok
    if compared == 0:
        print(f"compare: no figure with a `noise` has a record under {fresh}")
        return 1
    print(f"compare: {compared} figures, {bad} outside their noise")
    return 1 if bad else 0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("command", choices=["fill", "check", "compare"])
    ap.add_argument("--root", type=Path, default=repo_root(), help="the tree (default: this repo)")
    ap.add_argument("--fresh", type=Path, help="compare: the folder of regenerated records")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    try:
        if args.command == "fill":
            return fill(root)
        if args.command == "check":
            return check(root)
        if args.fresh is None:
            ap.error("compare needs --fresh DIR")
        return compare(root, args.fresh.resolve())
    except (OSError, tomllib.TOMLDecodeError) as e:
        print(f"figures: {e}")
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
