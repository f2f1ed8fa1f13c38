//! Every link in the README and in `docs/` resolves: a relative path names a file or folder of
//! the repository, and a `#fragment` names a heading of the page it points into (by GitHub's
//! rule for heading anchors). Links to the web are left alone (no network in the tests).

mod common;

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use common::repo;

/// The anchors GitHub gives a page's headings: lower case, punctuation dropped, spaces as
/// hyphens, a repeated heading numbered from `-1`.
fn anchors(markdown: &str) -> HashSet<String> {
    let mut seen = HashSet::new();
    let mut fence = false;
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        let Some(title) = line.strip_prefix('#').filter(|_| !fence) else {
            continue;
        };
        let title = title.trim_start_matches('#').trim();
        let base: String = title
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let mut slug = base.clone();
        let mut n = 1;
        while seen.contains(&slug) {
            slug = format!("{base}-{n}");
            n += 1;
        }
        seen.insert(slug);
    }
    seen
}

/// The targets of a page's inline links and images, outside code blocks and code spans.
fn links(markdown: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fence = false;
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            fence = !fence;
            continue;
        }
        if fence {
            continue;
        }
        // Code spans hold brackets and parentheses that are not links.
        let prose: String = line
            .split('`')
            .enumerate()
            .filter(|(i, _)| i % 2 == 0)
            .map(|(_, s)| s)
            .collect::<Vec<_>>()
            .join(" ");
        let mut rest = prose.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            out.push(after[..end].trim().to_string());
            rest = &after[end..];
        }
    }
    out
}

fn pages() -> Vec<PathBuf> {
    let mut v = vec![repo("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// What is wrong with `target` as a link from `page`, if anything.
fn broken(page: &Path, target: &str) -> Option<String> {
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (path, fragment) = match target.split_once('#') {
        Some((p, f)) => (p, Some(f)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        page.to_path_buf()
    } else {
        page.parent().unwrap().join(path)
    };
    if !file.exists() {
        return Some(format!("{} does not exist", file.display()));
    }
    let fragment = fragment?;
    if file.extension().is_none_or(|x| x != "md") {
        return Some(format!(
            "a #{fragment} into {}, which is no page",
            file.display()
        ));
    }
    let text = std::fs::read_to_string(&file).unwrap();
    (!anchors(&text).contains(fragment)).then(|| {
        format!(
            "{} has no heading whose anchor is #{fragment}",
            file.display()
        )
    })
}

#[test]
fn every_link_in_the_readme_and_docs_resolves() {
    let mut problems = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in links(&text) {
            checked += 1;
            if let Some(p) = broken(&page, &target) {
                problems.push(format!("{}: ({target}): {p}", page.display()));
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} links found: is the parser right?"
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_checker_finds_what_is_broken() {
    let readme = repo("README.md");
    assert_eq!(broken(&readme, "docs/physics.md#bring-your-own-hand"), None);
    assert_eq!(broken(&readme, "https://example.org/nowhere"), None);
    assert!(broken(&readme, "docs/nothing.md").is_some());
    assert!(broken(&readme, "docs/physics.md#no-such-heading").is_some());
    assert!(broken(&readme, "#no-such-heading").is_some());
    let a = anchors("# A: `b` c's\n## A: b cs\n```\n# not a heading\n```\n");
    assert_eq!(
        a,
        HashSet::from(["a-b-cs".to_string(), "a-b-cs-1".to_string()])
    );
    assert_eq!(
        links("see [x](a.md) and `[y](b.md)`, ![p](img/p.png)\n```\n[z](c.md)\n```"),
        vec!["a.md", "img/p.png"]
    );
}

#[test]
fn the_readme_is_a_guide_of_at_most_250_lines_that_starts_with_the_two_commands() {
    let text = std::fs::read_to_string(repo("README.md")).unwrap();
    let n = text.lines().count();
    assert!(
        n <= 250,
        "README.md has {n} lines; measurements belong in docs/"
    );
    let first_block: Vec<&str> = text
        .split("```sh\n")
        .nth(1)
        .unwrap()
        .split("```")
        .next()
        .unwrap()
        .lines()
        .collect();
    assert!(first_block[0].starts_with("cargo run --release -- run"));
    assert!(first_block[1].starts_with("cargo test"));
    // .ci/run runs exactly the README's test command.
    let ci = std::fs::read_to_string(repo(".ci/run")).unwrap();
    assert_eq!(ci.lines().last().map(str::trim), Some("cargo test"));
}
