//! README.md stays short and true: every command in its ```sh / ```bash blocks is one of the two
//! commands, a line `tools/demo.sh` runs, or one `tools/test.sh` runs (`vouched`); it has at most
//! 250 lines; every relative link in README.md and docs/**/*.md leads to a file.

use std::path::{Path, PathBuf};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

fn read(rel: &str) -> String {
    let p = Path::new(ROOT).join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The lines of a shell text with `\` continuations joined.
fn joined(text: &str) -> Vec<String> {
    let (mut out, mut cur) = (Vec::new(), String::new());
    for line in text.lines().map(str::trim_end) {
        match line.strip_suffix('\\') {
            Some(head) => cur.push_str(head),
            None => out.push(std::mem::take(&mut cur) + line),
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// One spelling for a command: quotes dropped, the demo's `$bin/` and `target/release/` prefixes
/// dropped, the demo's variables spelt as the paths they hold by default, white space collapsed.
fn normalise(cmd: &str) -> String {
    let s = cmd
        .replace('"', "")
        .replace("$bin/", "")
        .replace("target/release/", "")
        .replace("$src", "$out/goat-sources")
        .replace("$ds", "$out/dataset")
        .replace("$out", "demo-out");
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The commands of the ```sh and ```bash blocks of a Markdown text: comment lines and blank
/// lines skipped, trailing `# comments` cut, continuations joined, normalised.
fn commands(markdown: &str) -> Vec<String> {
    let (mut out, mut body, mut lang) = (Vec::new(), String::new(), None::<String>);
    for line in markdown.lines() {
        if let Some(info) = line.trim_start().strip_prefix("```") {
            match lang.take() {
                None => lang = Some(info.trim().to_string()),
                Some(l) if l == "sh" || l == "bash" => out.extend(joined(&body)),
                Some(_) => {}
            }
            body.clear();
        } else if lang.is_some() {
            body.push_str(line);
            body.push('\n');
        }
    }
    out.iter()
        .map(|c| c.trim())
        .filter(|c| !c.is_empty() && !c.starts_with('#'))
        .map(|c| normalise(c.split(" #").next().unwrap_or(c)))
        .filter(|c| !c.is_empty())
        .collect()
}

/// Commands the README may show that are not lines of the demo, and what runs each.
fn vouched(cmd: &str, test_sh: &str) -> bool {
    match cmd {
        "bash tools/demo.sh" | "bash tools/test.sh" => true,
        // tools/test.sh installs the package with this command (plus flags for CI's build).
        "pip install ./python" => joined(test_sh)
            .iter()
            .any(|l| l.contains(" -m pip install ") && l.ends_with(" ./python")),
        _ => false,
    }
}

/// The README's commands that nothing runs.
fn unrun(readme: &str, demo: &str, test_sh: &str) -> Vec<String> {
    let demo: Vec<String> = joined(demo).iter().map(|l| normalise(l)).collect();
    let run = |c: &String| demo.contains(c) || vouched(c, test_sh);
    commands(readme).into_iter().filter(|c| !run(c)).collect()
}

#[test]
fn every_readme_command_is_run_by_the_demo_or_the_test_suite() {
    let readme = read("README.md");
    assert!(commands(&readme).len() >= 3, "no commands in README.md");
    let bad = unrun(&readme, &read("tools/demo.sh"), &read("tools/test.sh"));
    assert!(bad.is_empty(), "README commands nothing runs: {bad:#?}");
}

#[test]
fn an_untested_readme_command_is_rejected() {
    let readme = "# x\n\n```sh\nbash tools/demo.sh   # the demo\n# a comment\n\n\
        goat-synth --out demo-out/dataset \\\n  --count 4 --seed 7\ngoat-frobnicate --all /data\n\
        ```\n\n```python\nimport os\n```\n\n```bash\npip install ./python\nrm -rf demo-out\n```\n";
    let demo = "ds=\"$out/dataset\"\n\"$bin/goat-synth\" --out \"$ds\" --count 4 --seed 7\n";
    let test_sh = "python3 -m pip install --quiet \\\n  --target t ./python\n";
    let bad = unrun(readme, demo, test_sh);
    assert_eq!(bad, ["goat-frobnicate --all /data", "rm -rf demo-out"]);
    // Without tools/test.sh's install line, `pip install ./python` is not vouched for either.
    assert_eq!(unrun(readme, demo, "").len(), 3);
}

#[test]
fn readme_is_at_most_250_lines() {
    let n = read("README.md").lines().count();
    assert!(n <= 250, "README.md has {n} lines; move detail to docs/");
}

fn markdown_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = entry.unwrap().path();
        if p.is_dir() {
            markdown_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "md") {
            out.push(p);
        }
    }
}

#[test]
fn relative_links_in_readme_and_docs_lead_to_files() {
    let root = Path::new(ROOT);
    let mut files = vec![root.join("README.md")];
    markdown_files(&root.join("docs"), &mut files);
    assert!(files.len() > 10, "docs/ not found");
    let mut broken = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for piece in text.split("](").skip(1) {
            let target = piece.split(')').next().unwrap_or("");
            let path = target.split('#').next().unwrap_or("");
            let external = path.contains("://") || path.starts_with("mailto:");
            if !path.is_empty() && !external && !f.parent().unwrap().join(path).exists() {
                broken.push(format!("{}: {target}", f.display()));
            }
        }
    }
    assert!(broken.is_empty(), "links to no file: {broken:#?}");
}
