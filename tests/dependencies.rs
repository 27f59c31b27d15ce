//! Every dependency a workspace manifest declares is used by the sources it
//! serves: `[dependencies]` by `src/` (and `build.rs`), `[dev-dependencies]`
//! by the tests, benches and examples, `[build-dependencies]` by `build.rs`.
//! A dependency left behind after a change costs every build its compile
//! time; this keeps the manifests honest without a tool to install.

use std::path::{Path, PathBuf};

/// The manifests of the workspace's packages, relative to the root: the
/// root package's and those of the `members` list of `[workspace]`.
fn manifests(root_manifest: &str) -> Vec<String> {
    let mut out = vec!["Cargo.toml".to_string()];
    let Some(start) = root_manifest.find("members = [") else {
        return out;
    };
    let list = &root_manifest[start..];
    let list = &list[..list.find(']').unwrap_or(list.len())];
    for member in list.split('"').skip(1).step_by(2) {
        out.push(format!("{member}/Cargo.toml"));
    }
    out
}

/// A declared dependency: its name as written and the section it is in.
struct Declared {
    name: String,
    section: String,
    optional: bool,
}

/// The dependency names of a manifest's `[dependencies]`,
/// `[dev-dependencies]` and `[build-dependencies]` tables (a line-based
/// reading: the workspace's manifests write one dependency a line).
fn declared(manifest: &str) -> Vec<Declared> {
    let mut section = String::new();
    let mut out = Vec::new();
    for line in manifest.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            section = line.trim_matches(|c| c == '[' || c == ']').to_string();
            continue;
        }
        if !matches!(
            section.as_str(),
            "dependencies" | "dev-dependencies" | "build-dependencies"
        ) || line.is_empty()
            || line.starts_with('#')
        {
            continue;
        }
        let name = line
            .split(['=', '.'])
            .next()
            .unwrap_or_default()
            .trim()
            .to_string();
        out.push(Declared {
            name,
            section: section.clone(),
            optional: line.contains("optional = true"),
        });
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n != "target") {
                rust_files(&path, out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Whether a source text names the crate in code (`name::`, `use name`,
/// `extern crate name`), comments left out.
fn names_crate(text: &str, krate: &str) -> bool {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let code = text
        .lines()
        .filter(|line| !line.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    code.match_indices(krate).any(|(i, _)| {
        let before = code[..i].chars().next_back();
        let after = &code[i + krate.len()..];
        // a whole identifier, not the head or tail of a longer one
        if before.is_some_and(is_ident) || after.chars().next().is_some_and(is_ident) {
            return false;
        }
        after.starts_with("::")
            || code[..i].ends_with("use ")
            || code[..i].ends_with("extern crate ")
    })
}

#[test]
fn every_declared_dependency_is_used() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut unused = Vec::new();
    let root_manifest = std::fs::read_to_string(root.join("Cargo.toml")).expect("root manifest");
    let manifests = manifests(&root_manifest);
    assert!(manifests.len() > 5, "the workspace members were not found");
    for manifest in &manifests {
        let path = root.join(manifest);
        let text = std::fs::read_to_string(&path).expect("workspace manifest");
        let dir = path.parent().expect("manifest folder");
        for dep in declared(&text) {
            let folders: &[&str] = match dep.section.as_str() {
                "dependencies" if dep.optional => &["src", "benches", "examples", "build.rs"],
                "dependencies" => &["src", "build.rs"],
                "dev-dependencies" => &["tests", "benches", "examples", "src"],
                _ => &["build.rs"],
            };
            let mut files = Vec::new();
            for folder in folders {
                let p = dir.join(folder);
                if p.is_file() {
                    files.push(p);
                } else {
                    rust_files(&p, &mut files);
                }
            }
            let krate = dep.name.replace('-', "_");
            let used = files
                .iter()
                .any(|f| std::fs::read_to_string(f).is_ok_and(|text| names_crate(&text, &krate)));
            if !used {
                unused.push(format!("{manifest} [{}] {}", dep.section, dep.name));
            }
        }
    }
    assert!(
        unused.is_empty(),
        "declared but not used (remove them, or move them to the section that uses them):\n  {}",
        unused.join("\n  ")
    );
}
