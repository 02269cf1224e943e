//! The figures checker (`tools/figures/figures.py`, `make figures-check`) on a copy of this
//! tree's docs and records: it passes as committed, and fails when a figure is edited by hand
//! or a measured number is typed outside a marker. The copy has no git history, so the
//! checker compares values and leaves the stale notes to `make figures-check` on the tree.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn copy_dir(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for entry in fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// README.md, docs/ (texts, figures.toml, records, images' records) and the tool.
fn tree_copy() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    fs::copy(root().join("README.md"), dir.path().join("README.md")).unwrap();
    copy_dir(&root().join("docs"), &dir.path().join("docs"));
    copy_dir(
        &root().join("tools/figures"),
        &dir.path().join("tools/figures"),
    );
    dir
}

fn check(tree: &Path) -> Output {
    Command::new("python3")
        .arg(tree.join("tools/figures/figures.py"))
        .args(["check", "--root"])
        .arg(tree)
        .output()
        .expect("python3 (Debian's python3 package) runs the figures checker")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The first marker of README.md (an ID follows `fig:`; the prose's `fig:…` example is no
/// marker): (its whole text, its ID, its value).
fn first_marker(readme: &str) -> (String, String, String) {
    let start = readme
        .match_indices("<!-- fig:")
        .map(|(i, _)| i)
        .find(|&i| readme[i + "<!-- fig:".len()..].starts_with(|c: char| c.is_ascii_alphanumeric()))
        .expect("README.md has a fig marker");
    let rest = &readme[start..];
    let end = rest.find("<!-- /fig -->").unwrap() + "<!-- /fig -->".len();
    let marker = &rest[..end];
    let id_end = marker.find(" -->").unwrap();
    let id = marker["<!-- fig:".len()..id_end].to_string();
    let value = marker[id_end + " -->".len()..marker.len() - "<!-- /fig -->".len()].to_string();
    (marker.to_string(), id, value)
}

#[test]
fn the_committed_docs_match_their_records() {
    let tree = tree_copy();
    let o = check(tree.path());
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("figures-check: ok"), "{}", text(&o));
}

#[test]
fn a_figure_edited_by_hand_fails_naming_file_line_and_id() {
    let tree = tree_copy();
    let path = tree.path().join("README.md");
    let readme = fs::read_to_string(&path).unwrap();
    let (marker, id, value) = first_marker(&readme);
    let edited = marker.replacen(&value, &format!("9{value}"), 1);
    fs::write(&path, readme.replacen(&marker, &edited, 1)).unwrap();
    let o = check(tree.path());
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let line = readme[..readme.find(&marker).unwrap()]
        .matches('\n')
        .count()
        + 1;
    let want = format!("README.md:{line}: fig '{id}' reads '9{value}'");
    assert!(text(&o).contains(&want), "{want:?} not in {}", text(&o));
}

#[test]
fn a_number_typed_outside_a_marker_fails() {
    let tree = tree_copy();
    let path = tree.path().join("docs/RESULTS.md");
    let results = fs::read_to_string(&path).unwrap();
    fs::write(
        &path,
        format!("{results}\nThe kernel now takes 0.123 ms.\n"),
    )
    .unwrap();
    let o = check(tree.path());
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let line = results.matches('\n').count() + 2;
    let want = format!("docs/RESULTS.md:{line}: '0.123 ms' is a number with a unit outside");
    assert!(text(&o).contains(&want), "{want:?} not in {}", text(&o));
}
