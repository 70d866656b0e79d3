//! Every relative link and image in the repository's markdown resolves to a
//! file or directory of the repository (and, where git can say, a tracked
//! one: results/ is git-ignored, so a picture left out of a commit still sits
//! in the working tree but not in a clone).
//!
//! Checked: inline links and images `[text](target)`, `![alt](target)`, and
//! reference definitions `[label]: target`, outside fenced code blocks and
//! inline code spans. Targets are relative to the markdown file (a leading
//! `/` to the repository root, as GitHub renders it); `#anchor` and `?query`
//! are cut off; URLs (`http:`, `https:`, `mailto:`, any scheme) and pure
//! `#anchor`s are not checked.

use crate::common::{root, tmp};
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};
use std::process::Command;

/// The markdown files checked, relative to `root`: README.md, every
/// `docs/**/*.md`, the READMEs of bench/, reference/, results/ and
/// assets/, where present, and each committed homework report, `report/*/README.md`.
fn markdown_files(root: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = ["README.md", "bench/README.md", "reference/README.md", "results/README.md", "assets/README.md"]
        .iter()
        .map(PathBuf::from)
        .filter(|p| root.join(p).is_file())
        .collect();
    if let Ok(entries) = std::fs::read_dir(root.join("report")) {
        out.extend(entries.flatten().map(|e| Path::new("report").join(e.file_name()).join("README.md")).filter(|p| root.join(p).is_file()));
    }
    let mut stack = vec![PathBuf::from("docs")];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(root.join(&dir)) else { continue };
        for entry in entries.flatten() {
            let rel = dir.join(entry.file_name());
            let Ok(kind) = entry.file_type() else { continue };
            if kind.is_dir() {
                stack.push(rel);
            } else if kind.is_file() && rel.extension().is_some_and(|e| e == "md") {
                out.push(rel);
            }
        }
    }
    out.sort();
    out
}

/// `text` with every inline code span's content (backticks included) turned
/// into spaces, newlines kept. A span opens with a run of N backticks and
/// closes at the next run of exactly N; an unclosed run is literal text.
fn blank_code_spans(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = b.to_vec();
    let run_at = |i: usize| b[i..].iter().take_while(|&&c| c == b'`').count();
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'`' {
            i += 1;
            continue;
        }
        let n = run_at(i);
        let mut j = i + n;
        let mut close = None;
        while j < b.len() {
            if b[j] == b'`' {
                let m = run_at(j);
                if m == n {
                    close = Some(j + m);
                    break;
                }
                j += m;
            } else {
                j += 1;
            }
        }
        match close {
            Some(end) => {
                for c in &mut out[i..end] {
                    if *c != b'\n' {
                        *c = b' ';
                    }
                }
                i = end;
            }
            None => i += n,
        }
    }
    // Only ASCII bytes were replaced, by ASCII: still UTF-8.
    String::from_utf8(out).expect("UTF-8 in, UTF-8 out")
}

/// The target of an inline link whose `(` is at the start of `s`: up to the
/// matching `)` (balanced parentheses inside), or `<...>`; a title after
/// whitespace is dropped.
fn inline_target(s: &str) -> Option<String> {
    let rest = s.strip_prefix('(')?.trim_start();
    if let Some(angled) = rest.strip_prefix('<') {
        return angled.find('>').map(|e| angled[..e].to_string());
    }
    let mut depth = 0usize;
    for (i, c) in rest.char_indices() {
        match c {
            '(' => depth += 1,
            ')' if depth == 0 => return Some(rest[..i].to_string()),
            ')' => depth -= 1,
            c if c.is_whitespace() => return Some(rest[..i].to_string()),
            _ => {}
        }
    }
    None
}

/// The target of a reference definition line (`[label]: target "title"`,
/// indented at most three spaces; `[^note]:` footnotes are not links).
fn definition_target(line: &str) -> Option<String> {
    let indent = line.len() - line.trim_start_matches(' ').len();
    let rest = line.get(indent..)?.strip_prefix('[')?;
    if indent > 3 || rest.starts_with('^') {
        return None;
    }
    let close = rest.find("]:")?;
    if close == 0 || rest[..close].contains('[') {
        return None;
    }
    let target = rest[close + 2..].trim_start();
    let target = match target.strip_prefix('<') {
        Some(angled) => &angled[..angled.find('>')?],
        None => target.split_whitespace().next()?,
    };
    Some(target.to_string())
}

/// `(line, target)` for each link, image and reference definition of a
/// markdown text, lines from 1, in order.
pub fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    // Paragraph-like blocks outside fences: (first line number, lines).
    let mut blocks: Vec<(usize, Vec<&str>)> = Vec::new();
    let mut fence: Option<(char, usize)> = None;
    let mut current: Option<(usize, Vec<&str>)> = None;
    for (k, line) in text.lines().enumerate() {
        let n = k + 1;
        let trimmed = line.trim_start_matches(' ');
        let indent = line.len() - trimmed.len();
        let ticks = |ch: char| trimmed.chars().take_while(|&c| c == ch).count();
        if let Some((ch, len)) = fence {
            // A closing fence: the same character, at least as long, nothing after.
            if indent <= 3 && ticks(ch) >= len && trimmed.trim_start_matches(ch).trim().is_empty() {
                fence = None;
            }
            continue;
        }
        let opening = ['`', '~'].into_iter().find(|&ch| indent <= 3 && ticks(ch) >= 3);
        if let Some(ch) = opening {
            blocks.extend(current.take());
            fence = Some((ch, ticks(ch)));
            continue;
        }
        if line.trim().is_empty() {
            blocks.extend(current.take());
            continue;
        }
        current.get_or_insert_with(|| (n, Vec::new())).1.push(line);
    }
    blocks.extend(current);

    for (first, lines) in blocks {
        let text = blank_code_spans(&lines.join("\n"));
        for (k, line) in text.lines().enumerate() {
            if let Some(t) = definition_target(line) {
                out.push((first + k, t));
            }
        }
        for (pos, _) in text.match_indices("](") {
            if let Some(t) = inline_target(&text[pos + 1..]) {
                let line = first + text[..pos].matches('\n').count();
                out.push((line, t));
            }
        }
    }
    out.sort_by_key(|(line, _)| *line);
    out
}

/// Whether a target is left unchecked: empty, a pure `#anchor`, or a URL.
fn is_external(target: &str) -> bool {
    if target.is_empty() || target.starts_with('#') {
        return true;
    }
    // A URI scheme: a letter, then letters, digits, `+`, `-` or `.`, then `:`.
    match target.split_once(':') {
        Some((scheme, _)) => {
            scheme.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        }
        None => false,
    }
}

/// `%XX` escapes decoded (`my%20file.md`).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%' && i + 2 < b.len() {
            if let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((h * 16 + l) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The repository-relative path a target of `file` (repository-relative)
/// names, `#anchor`/`?query` cut; `None` when it leaves the repository.
fn resolve(file: &Path, target: &str) -> Option<PathBuf> {
    let path = target.split(['#', '?']).next().unwrap_or("");
    let path = percent_decode(path);
    let joined = match path.strip_prefix('/') {
        Some(from_root) => PathBuf::from(from_root),
        None => file.parent().unwrap_or(Path::new("")).join(&path),
    };
    let mut out = PathBuf::new();
    for c in joined.components() {
        match c {
            Component::Normal(p) => out.push(p),
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(out)
}

/// `FILE:LINE: target` for every checked link of the markdown below `root`
/// whose target `exists` rejects (a repository-relative path; `""` is the
/// root) or that leaves the repository.
fn links_failing(root: &Path, exists: &dyn Fn(&Path) -> bool) -> Vec<String> {
    let mut out = Vec::new();
    for file in markdown_files(root) {
        let text = std::fs::read_to_string(root.join(&file)).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        for (line, target) in links(&text) {
            if is_external(&target) {
                continue;
            }
            let ok = resolve(&file, &target).is_some_and(|p| exists(&p));
            if !ok {
                out.push(format!("{}:{line}: {target}", file.display()));
            }
        }
    }
    out
}

/// Links whose target is neither a file nor a directory below `root`.
pub fn broken_links(root: &Path) -> Vec<String> {
    links_failing(root, &|p: &Path| root.join(p).exists())
}

/// Links whose target git does not track (a tracked file, or a directory
/// holding one); `None` where `root` is not a git checkout or git is absent.
fn untracked_links(root: &Path) -> Option<Vec<String>> {
    let out = Command::new("git").arg("-C").arg(root).args(["ls-files", "-z"]).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let mut tracked: BTreeSet<PathBuf> = BTreeSet::new();
    for name in out.stdout.split(|&c| c == 0).filter(|n| !n.is_empty()) {
        let p = PathBuf::from(String::from_utf8_lossy(name).into_owned());
        tracked.extend(p.ancestors().map(Path::to_path_buf));
    }
    Some(links_failing(root, &|p: &Path| tracked.contains(p)))
}

#[test]
fn the_repository_markdown_links_resolve() {
    let broken = broken_links(root());
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    if let Some(untracked) = untracked_links(root()) {
        assert!(untracked.is_empty(), "links to files that exist here but git does not track (absent from a clone):\n{}", untracked.join("\n"));
    }
}

#[test]
fn broken_links_are_found_and_code_urls_and_anchors_are_not_checked() {
    // The repository is `repo/`; `outside.md` beside it exists but is not in it.
    let top = tmp("fixture");
    let dir = top.join("repo");
    std::fs::create_dir_all(dir.join("docs/sub")).unwrap();
    std::fs::create_dir_all(dir.join("img")).unwrap();
    std::fs::write(dir.join("img/plot.png"), b"").unwrap();
    std::fs::write(dir.join("a.md"), "").unwrap();
    std::fs::write(top.join("outside.md"), "").unwrap();
    let readme = "\
# Title

A [good link](a.md#usage) and ![a picture (png)](img/plot.png \"title\"), a
[directory](docs/) and a [broken one](missing.md#x).
A link [split
over lines](gone/split.md) and one to the [root](/a.md).

```sh
[in a fence](fenced.md)
```

Inline `[in code](code.md)` and ``a `[tick]`(x) [span](span.md)`` and
`a span
over two lines [x](wrapped.md)` are code;
[web](https://example.com/nope.md), [mail](mailto:a@b.c), [anchor](#title),
[up and out](../outside.md).

[ref]: a.md
[dead ref]: <dead ref.md> \"t\"
[^note]: not.md
";
    std::fs::write(dir.join("README.md"), readme).unwrap();
    std::fs::write(dir.join("docs/sub/guide.md"), "See [top](../../a.md), [me](guide.md) and [x](x.md).\n\n~~~\n[t](tilde.md)\n~~~\n")
        .unwrap();
    std::fs::write(dir.join("docs/notes.txt"), "[not markdown](nope.md)\n").unwrap();

    let broken = broken_links(&dir);
    assert_eq!(
        broken,
        [
            "README.md:4: missing.md#x",
            "README.md:6: gone/split.md",
            "README.md:16: ../outside.md",
            "README.md:19: dead ref.md",
            "docs/sub/guide.md:1: x.md",
        ],
        "{broken:#?}"
    );
    // The checks are not vacuous: the same tree with the targets written has none.
    let written = ["missing.md", "gone/split.md", "dead ref.md", "docs/sub/x.md"];
    for p in written {
        std::fs::create_dir_all(dir.join(p).parent().unwrap()).unwrap();
        std::fs::write(dir.join(p), "").unwrap();
    }
    assert_eq!(broken_links(&dir), ["README.md:16: ../outside.md"]);

    // With git: the targets written after `git add` exist but are not tracked.
    let git = |args: &[&str]| Command::new("git").arg("-C").arg(&dir).args(args).output().is_ok_and(|o| o.status.success());
    if git(&["init", "-q"]) && git(&["add", "README.md", "a.md", "img", "docs/sub/guide.md"]) {
        let untracked = untracked_links(&dir).expect("a git checkout");
        assert_eq!(
            untracked,
            [
                "README.md:4: missing.md#x",
                "README.md:6: gone/split.md",
                "README.md:16: ../outside.md",
                "README.md:19: dead ref.md",
                "docs/sub/guide.md:1: x.md",
            ],
            "{untracked:#?}"
        );
    }
    let _ = std::fs::remove_dir_all(&top);
}
