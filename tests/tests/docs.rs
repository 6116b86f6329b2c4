//! The user documentation stays honest: every Rust block of `README.md` and `docs/*.md` is
//! compiled somewhere (a file included as crate or module docs, so `cargo test --doc` runs it;
//! the tutorial's blocks are the example crate's code, verbatim, which CI builds and runs),
//! and nothing user-facing points at files users do not have (the team's notes).

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Files under `dir` (recursively) whose name ends with one of `exts`, skipping build output.
fn files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        let ty = e.file_type().unwrap();
        if ty.is_symlink() || name == "target" || name.starts_with('.') {
            continue;
        }
        if ty.is_dir() {
            files(&p, exts, out);
        } else if exts.iter().any(|x| name.ends_with(x)) {
            out.push(p);
        }
    }
}

/// The Rust code blocks of a markdown text: ```` ```rust ```` fences, with their attributes.
fn rust_blocks(md: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut lines = md.lines();
    while let Some(l) = lines.next() {
        let Some(info) = l.trim_start().strip_prefix("```") else {
            continue;
        };
        let mut body = String::new();
        for b in lines.by_ref() {
            if b.trim_start().starts_with("```") {
                break;
            }
            body.push_str(b);
            body.push('\n');
        }
        if info.split(',').next() == Some("rust") {
            out.push((info.to_owned(), body));
        }
    }
    out
}

fn guide_pages() -> Vec<PathBuf> {
    let mut pages = vec![root().join("README.md")];
    files(&root().join("docs"), &[".md"], &mut pages);
    pages.sort();
    pages
}

#[test]
fn every_rust_block_of_the_guide_is_compiled() {
    let mut sources = Vec::new();
    for dir in ["runtime", "macros", "ros", "codegen", "distributed"] {
        files(&root().join(dir), &[".rs"], &mut sources);
    }
    let sources: String = sources.iter().map(|p| read(p)).collect();
    let example = {
        let mut f = Vec::new();
        files(&root().join("examples/unicycle/src"), &[".rs"], &mut f);
        f.iter().map(|p| read(p)).collect::<String>()
    };
    let mut checked = 0;
    for page in guide_pages() {
        let text = read(&page);
        let name = page.file_name().unwrap().to_string_lossy().into_owned();
        let blocks = rust_blocks(&text);
        if blocks.is_empty() {
            continue;
        }
        if name == "tutorial.md" {
            for (_, body) in &blocks {
                assert!(
                    example.contains(body.trim_end()),
                    "docs/tutorial.md shows code that is not in examples/unicycle:\n{body}"
                );
            }
        } else {
            let path = if name == "README.md" {
                name.clone()
            } else {
                format!("docs/{name}")
            };
            assert!(
                sources.contains(&format!("include_str!(\"../{path}\")")),
                "{} has Rust blocks but no crate includes it as documentation \
                 (`include_str!(\"../{path}\")`), so they are not compiled",
                page.display()
            );
            for (info, _) in &blocks {
                assert!(
                    !info.contains("ignore"),
                    "{}: a block marked `{info}` is not compiled",
                    page.display()
                );
            }
        }
        checked += blocks.len();
    }
    assert!(checked >= 15, "{checked} blocks checked");
}

#[test]
fn nothing_user_facing_points_at_the_team_notes() {
    let mut user_facing = guide_pages();
    user_facing.push(root().join("ARCHITECTURE.md"));
    user_facing.push(root().join("BENCHMARKS.md"));
    for dir in [
        "runtime",
        "macros",
        "ros",
        "codegen",
        "problems",
        "examples",
        "distributed",
        "cli",
        "report",
    ] {
        files(
            &root().join(dir),
            &[".rs", ".md", ".toml"],
            &mut user_facing,
        );
    }
    for p in &user_facing {
        let text = read(p);
        // The notes' file names and their section numbers ("spec §6.1") point nowhere for a
        // user; the thesis's own sections ("thesis §4.4") are public.
        for bad in [
            "shared/spec",
            "shared/thesis",
            "../shared",
            "spec §",
            "scenarios.md",
            "algorithm.md",
        ] {
            assert!(
                !text.contains(bad),
                "{} mentions `{bad}`, which users do not have",
                p.display()
            );
        }
    }
}
