"""The figures checker on small synthetic trees: what passes, what fails, what is stale.

Run by `make figures-check` (python3 -m unittest); tests/figures.rs runs the checker on a
copy of the real docs.
"""

import io
import json
import subprocess
import sys
import tempfile
import unittest
from contextlib import redirect_stdout
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import figures  # noqa: E402

TOML = """
[fig."k.ms"]
record = "docs/results/r/k.json"
json = "rows[mesh=dragon].ms"
format = "{:.2f} ms"
noise = 0.5

[fig."k.ratio"]
record = "docs/results/r/log.txt"
regex = 'ratio ([0-9.]+)'
format = "{:.1f}×"

[fig."k.worst"]
record = "docs/results/r/log.txt"
regex = 'dev ([0-9.e-]+)'
reduce = "max"
format = "{:.1e}"
stale_in = "k.commit"

[fig."k.commit"]
record = "docs/results/r/k.json"
provenance = true

[[allow]]
text = "1.6 ms alone"
reason = "the thesis' GTX 970 figure"
"""

README = (
    "Kernel: <!-- fig:k.ms -->1.23 ms<!-- /fig -->, ratio <!-- fig:k.ratio -->6.9×<!-- /fig -->;"
    " the thesis: 1.6 ms alone. A 1920×1080 frame, a 128 × 128 table, 100 iterations.\n"
    "Worst <!-- fig:k.worst -->3.1e-7<!-- /fig --> (<!-- fig:k.commit -->measured at 1234567<!-- /fig -->).\n"
)


def git(root, *args):
    subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True)


class Tree:
    """A tiny repository: README.md, docs/figures.toml, one record folder."""

    def __init__(self, with_git=False):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = Path(self.tmp.name)
        (self.root / "docs/results/r").mkdir(parents=True)
        (self.root / "src").mkdir()
        (self.root / "src/kernel.cl").write_text("// v1\n")
        (self.root / "docs/figures.toml").write_text(TOML)
        (self.root / "README.md").write_text(README)
        rows = {"rows": [{"mesh": "bunny", "ms": 0.1}, {"mesh": "dragon", "ms": 1.234}]}
        (self.root / "docs/results/r/k.json").write_text(json.dumps(rows))
        (self.root / "docs/results/r/log.txt").write_text("median ratio 6.93 over 3 pairs\ndev 2.5e-7\ndev 3.1e-7\ndev 2.9e-7\n")
        self.provenance("1234567")
        if with_git:
            git(self.root, "init", "-q")
            git(self.root, "config", "user.email", "t@t")
            git(self.root, "config", "user.name", "t")
            git(self.root, "add", ".")
            git(self.root, "commit", "-qm", "code")
            head = subprocess.run(
                ["git", "-C", str(self.root), "rev-parse", "--short=7", "HEAD"],
                capture_output=True, text=True, check=True,
            ).stdout.strip()
            self.provenance(head)
            self.edit("measured at 1234567", f"measured at {head}")
            git(self.root, "add", ".")
            git(self.root, "commit", "-qm", "record")

    def provenance(self, commit):
        (self.root / "docs/results/r/README.md").write_text(
            f"# r\n- commit: {commit}\n- measures: src/\n- command: `bench`\n"
        )

    def run(self, *args):
        out = io.StringIO()
        with redirect_stdout(out):
            rc = figures.main([*args, "--root", str(self.root)])
        return rc, out.getvalue()

    def edit(self, old, new):
        p = self.root / "README.md"
        text = p.read_text()
        self.assert_in(old, text)
        p.write_text(text.replace(old, new))

    @staticmethod
    def assert_in(needle, hay):
        if needle not in hay:
            raise AssertionError(f"{needle!r} not in {hay!r}")


class TreeCase(unittest.TestCase):
    def tree(self, with_git=False):
        t = Tree(with_git)
        self.addCleanup(t.tmp.cleanup)
        return t


class CheckTest(TreeCase):
    def test_markers_from_their_records_pass(self):
        t = self.tree()
        rc, out = t.run("check")
        self.assertEqual(rc, 0, out)

    def test_a_hand_edited_marker_fails_with_file_line_and_id(self):
        t = self.tree()
        t.edit("1.23 ms<!--", "1.20 ms<!--")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("README.md:1: fig 'k.ms' reads '1.20 ms' but its record gives '1.23 ms'", out)

    def test_a_number_typed_outside_a_marker_fails(self):
        t = self.tree()
        t.edit("100 iterations", "100 iterations in 4.2 ms")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("README.md:1: '4.2 ms' is a number with a unit outside a fig marker", out)

    def test_ratios_percentages_and_ranges_are_numbers(self):
        for typed in ["3.5×", "44 %", "2.3–54 ms", "4.14 TB/s", "5.4e-16 × diagonal", "FLIP 0.24"]:
            t = self.tree()
            t.edit("100 iterations", f"100 iterations, {typed}")
            rc, out = t.run("check")
            self.assertEqual(rc, 1, typed)
            self.assertIn("outside a fig marker", out, typed)

    def test_reduce_takes_the_worst_match(self):
        t = self.tree()
        t.edit("3.1e-7<", "2.5e-7<")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("fig 'k.worst' reads '2.5e-7' but its record gives '3.1e-7'", out)

    def test_a_cell_needs_its_provenance_figure_in_the_same_file(self):
        t = self.tree()
        t.edit(" (<!-- fig:k.commit -->measured at 1234567<!-- /fig -->)", "")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("its provenance figure 'k.commit' is not in the same file", out)

    def test_an_unknown_id_and_a_missing_record_fail(self):
        t = self.tree()
        t.edit("fig:k.ms -->", "fig:k.nope -->")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("unknown fig 'k.nope'", out)
        t = self.tree()
        (t.root / "docs/results/r/log.txt").unlink()
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("record docs/results/r/log.txt is missing", out)

    def test_an_unused_allowlist_entry_fails(self):
        t = self.tree()
        t.edit("the thesis: 1.6 ms alone.", "")
        rc, out = t.run("check")
        self.assertEqual(rc, 1)
        self.assertIn("allow entry '1.6 ms alone' matches no doc", out)

    def test_fill_rewrites_values_from_records(self):
        t = self.tree()
        (t.root / "docs/results/r/log.txt").write_text("median ratio 7.04\ndev 4.44e-7\n")
        self.assertEqual(t.run("check")[0], 1)
        rc, _ = t.run("fill")
        self.assertEqual(rc, 0)
        self.assertIn("<!-- fig:k.ratio -->7.0×<!-- /fig -->", (t.root / "README.md").read_text())
        self.assertEqual(t.run("check")[0], 0)


class StaleTest(TreeCase):
    def test_code_changed_after_the_record_makes_it_stale_in_the_text(self):
        t = self.tree(with_git=True)
        self.assertEqual(t.run("check")[0], 0)
        (t.root / "src/kernel.cl").write_text("// v2\n")
        git(t.root, "commit", "-qam", "faster kernel")
        rc, out = t.run("check")
        self.assertEqual(rc, 1, out)
        self.assertIn("(measured at ", out)
        t.run("fill")
        text = (t.root / "README.md").read_text()
        self.assertRegex(text, r"1\.23 ms \(measured at [0-9a-f]{7}, before [0-9a-f]{7}\)")
        # The table cell leaves the note to its provenance figure.
        self.assertIn("<!-- fig:k.worst -->3.1e-7<!-- /fig -->", text)
        self.assertRegex(text, r"fig:k.commit -->measured at [0-9a-f]{7}, before [0-9a-f]{7}<")
        self.assertEqual(t.run("check")[0], 0)

    def test_the_note_names_the_first_change_and_stays(self):
        t = self.tree(with_git=True)
        (t.root / "src/kernel.cl").write_text("// v2\n")
        git(t.root, "commit", "-qam", "first change")
        first = subprocess.run(
            ["git", "-C", str(t.root), "rev-parse", "--short=7", "HEAD"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()
        t.run("fill")
        git(t.root, "commit", "-qam", "fill")
        (t.root / "src/kernel.cl").write_text("// v3\n")
        git(t.root, "commit", "-qam", "second change")
        rc, out = t.run("check")
        self.assertEqual(rc, 0, out)
        self.assertIn(f", before {first})", (t.root / "README.md").read_text())

    def test_docs_changed_after_the_record_is_not_stale(self):
        t = self.tree(with_git=True)
        readme = t.root / "README.md"
        readme.write_text(readme.read_text() + "More words.\n")
        git(t.root, "commit", "-qam", "docs")
        rc, out = t.run("check")
        self.assertEqual(rc, 0, out)


class CompareTest(TreeCase):
    def test_fresh_records_within_noise_pass_and_outside_fail(self):
        t = self.tree()
        fresh = Path(t.tmp.name) / "fresh"
        (fresh / "docs/results/r").mkdir(parents=True)
        rows = {"rows": [{"mesh": "dragon", "ms": 1.5}]}
        (fresh / "docs/results/r/k.json").write_text(json.dumps(rows))
        rc, out = t.run("compare", "--fresh", str(fresh))
        self.assertEqual(rc, 0, out)
        rows["rows"][0]["ms"] = 2.5
        (fresh / "docs/results/r/k.json").write_text(json.dumps(rows))
        rc, out = t.run("compare", "--fresh", str(fresh))
        self.assertEqual(rc, 1, out)
        self.assertIn("BAD k.ms", out)


if __name__ == "__main__":
    unittest.main()
