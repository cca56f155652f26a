//! The README stays a page a new user reads: under 500 lines, in the order quick start,
//! `cargo install`, reading the report (with its screenshot), the method; everything
//! longer lives in docs/, and every link between them lands on a file and a heading
//! that exist.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

mod common;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The anchor GitHub gives a heading: lower case, spaces to hyphens, punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The text outside fenced code blocks.
fn prose(text: &str) -> Vec<&str> {
    let mut fenced = false;
    text.lines()
        .filter(|l| {
            if l.starts_with("```") {
                fenced = !fenced;
                return false;
            }
            !fenced
        })
        .collect()
}

/// The anchors of a Markdown file's headings (repeats numbered as GitHub does).
fn anchors(text: &str) -> HashSet<String> {
    let mut seen = HashSet::new();
    for l in prose(text) {
        let hashes = l.chars().take_while(|&c| c == '#').count();
        if hashes > 0 && l[hashes..].starts_with(' ') {
            let base = slug(&l[hashes..]);
            let mut a = base.clone();
            let mut n = 0;
            while seen.contains(&a) {
                n += 1;
                a = format!("{base}-{n}");
            }
            seen.insert(a);
        }
    }
    seen
}

/// The targets of a Markdown file's links (`[text](target)`), outside code.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for l in prose(text) {
        // Inline code spans hold no links.
        let bare: String = l.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut rest = bare.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            out.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    out
}

fn docs() -> Vec<PathBuf> {
    let mut files = vec![common::root().join("README.md")];
    let mut more: Vec<PathBuf> = std::fs::read_dir(common::root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    more.sort();
    files.extend(more);
    files
}

#[test]
fn the_readme_is_short_and_in_the_order_a_new_user_needs() {
    let root = common::root();
    let readme = read(&root.join("README.md"));
    let lines = readme.lines().count();
    assert!(lines < 500, "README.md has {lines} lines");
    let at = |text: &str| {
        readme
            .find(text)
            .unwrap_or_else(|| panic!("README.md lacks {text:?}"))
    };
    let order = [
        at("## Quick start"),
        at(".ci/setup && cargo run --release -- report"),
        at(".ci/setup && cargo test"),
        at("cargo install --path ."),
        at("## Reading the report"),
        at("](docs/report.png)"),
        at("## The method"),
    ];
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{order:?}");
    let png = std::fs::read(root.join("docs/report.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "docs/report.png is a PNG");
    assert!(
        png.len() < 400_000,
        "docs/report.png is {} bytes",
        png.len()
    );
    // The performance internals and the command reference are in docs/, linked.
    for doc in [
        "docs/performance.md",
        "docs/commands.md",
        "docs/evidence.md",
        "docs/robustness.md",
        "docs/model-file.md",
        "docs/method.md",
    ] {
        assert!(
            readme.contains(&format!("]({doc}")),
            "README.md links {doc}"
        );
    }
    assert!(!readme.contains("<!-- bench:start -->"));
    // The statistical claims keep their tables beside them.
    for marker in [
        "<!-- coverage:start -->",
        "<!-- sites-remaining-default:start -->",
    ] {
        assert!(readme.contains(marker), "{marker}");
    }
    let perf = read(&root.join("docs/performance.md"));
    for marker in ["<!-- bench:start -->", "<!-- calibrate:start -->"] {
        assert!(perf.contains(marker), "docs/performance.md: {marker}");
    }
}

#[test]
fn every_link_between_the_docs_lands() {
    let files = docs();
    assert!(files.len() > 3);
    let mut checked = 0;
    for file in &files {
        let text = read(file);
        for link in links(&text) {
            if link.starts_with("http://") || link.starts_with("https://") {
                continue;
            }
            let (path, anchor) = link.split_once('#').unwrap_or((&link, ""));
            let target = if path.is_empty() {
                file.clone()
            } else {
                file.parent().unwrap().join(path)
            };
            assert!(
                target.exists(),
                "{}: link {link} to a missing file",
                file.display()
            );
            if !anchor.is_empty() {
                assert!(
                    anchors(&read(&target)).contains(anchor),
                    "{}: link {link} to a missing heading",
                    file.display()
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked} links checked");
    // The checker sees a wrong anchor.
    assert!(!anchors("## Field calibration: `calibrate`").contains("field-calibration"));
    assert!(anchors("## Field calibration: `calibrate`").contains("field-calibration-calibrate"));
}
