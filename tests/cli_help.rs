//! Every command's `--help`, byte for byte against tests/golden/help/*.txt: the help texts
//! clap derives from the library's enums and doc comments must not change by accident (the
//! value lists and per-value help of `--device`, `--layout`, `--interop`, …).
//!
//! After a deliberate change: `PBRCL_BLESS_HELP=1 cargo test --test cli_help` rewrites the
//! files; review `git diff tests/golden/help` before committing.

mod common;

use std::path::PathBuf;

/// Each help page: its golden file's stem and the arguments before `--help`.
const PAGES: &[(&str, &[&str])] = &[
    ("pbrcl", &[]),
    ("smooth", &["smooth"]),
    ("compute", &["compute"]),
    ("info", &["info"]),
    ("bench", &["bench"]),
    ("bench_frame", &["bench", "frame"]),
    ("bench_kernels", &["bench", "kernels"]),
    ("bench_variants", &["bench", "variants"]),
    ("bench_ladder", &["bench", "ladder"]),
    ("bench_memory", &["bench", "memory"]),
    ("bench_e2e", &["bench", "e2e"]),
    ("bench_read", &["bench", "read"]),
    ("chart", &["chart"]),
    ("mesh", &["mesh"]),
    ("mesh_convert", &["mesh", "convert"]),
    ("mesh_subdivide", &["mesh", "subdivide"]),
    ("mesh_generate", &["mesh", "generate"]),
    ("render", &["render"]),
    ("stability", &["stability"]),
    ("soak", &["soak"]),
    ("view", &["view"]),
    ("interop_probe", &["interop-probe"]),
];

fn golden(stem: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("tests/golden/help/{stem}.txt"))
}

#[test]
fn every_help_page_is_its_golden_file_byte_for_byte() {
    let bless = std::env::var_os("PBRCL_BLESS_HELP").is_some();
    let mut changed = Vec::new();
    for (stem, args) in PAGES {
        let mut full = args.to_vec();
        full.push("--help");
        let o = common::cli::pbrcl(&full);
        assert!(
            o.status.success(),
            "pbrcl {full:?}: {}",
            common::cli::stderr(&o)
        );
        assert!(!o.stdout.is_empty(), "pbrcl {full:?} printed no help");
        let path = golden(stem);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &o.stdout).unwrap();
            continue;
        }
        let want = std::fs::read(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (PBRCL_BLESS_HELP=1 writes it)", path.display()));
        if want != o.stdout {
            let got = String::from_utf8_lossy(&o.stdout);
            let want = String::from_utf8_lossy(&want);
            let first = got
                .lines()
                .zip(want.lines())
                .position(|(g, w)| g != w)
                .unwrap_or(got.lines().count().min(want.lines().count()));
            changed.push(format!(
                "pbrcl {} --help differs from {} at line {}:\n  got:  {:?}\n  want: {:?}",
                args.join(" "),
                path.display(),
                first + 1,
                got.lines().nth(first).unwrap_or("<end>"),
                want.lines().nth(first).unwrap_or("<end>"),
            ));
        }
    }
    assert!(changed.is_empty(), "{}", changed.join("\n"));
}

/// The visible subcommands `pbrcl ARGS --help` lists (none when it lists no Commands:).
fn commands_of(args: &[&str]) -> Vec<String> {
    let mut a = args.to_vec();
    a.push("--help");
    let o = common::cli::pbrcl(&a);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let Some(section) = text.split("Commands:").nth(1) else {
        return Vec::new();
    };
    section
        .split("\n\n")
        .next()
        .unwrap()
        .lines()
        // A command's line starts two spaces in; a wrapped description further.
        .filter_map(|l| l.strip_prefix("  ").filter(|r| !r.starts_with(' ')))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// The pages above are every visible subcommand, nested ones too (`bench read`): a new one
/// needs its golden file.
#[test]
fn the_pages_cover_every_visible_subcommand() {
    let commands = commands_of(&[]);
    assert!(commands.len() >= 10, "{commands:?}");
    let covered = |path: &[&str]| PAGES.iter().any(|(_, args)| *args == path);
    for c in &commands {
        assert!(covered(&[c]), "pbrcl {c} has no golden help page");
        for sub in commands_of(&[c]) {
            assert!(
                covered(&[c, &sub]),
                "pbrcl {c} {sub} has no golden help page"
            );
        }
    }
}
