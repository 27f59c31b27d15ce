//! The diagnostic code registry against the language reference and the
//! sources: docs/language.md's table lists exactly the registered codes
//! (with their titles), and every code written as a string is registered.

use bg_lang::diag::codes::{self, Code};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The rows `| E0401 | title |` of docs/language.md's table of codes.
fn doc_table() -> Vec<(String, String)> {
    let doc = std::fs::read_to_string(root().join("docs/language.md")).unwrap();
    doc.lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l
                .trim()
                .strip_prefix('|')?
                .strip_suffix('|')?
                .split(" | ")
                .collect();
            let [code, title] = cells[..] else {
                return None;
            };
            let code = code.trim();
            is_code(code).then(|| (code.to_string(), title.trim().to_string()))
        })
        .collect()
}

fn is_code(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 5 && matches!(b[0], b'E' | b'W') && b[1..].iter().all(u8::is_ascii_digit)
}

#[test]
fn doc_table_lists_exactly_the_registry() {
    let doc = doc_table();
    let doc_ids: Vec<&str> = doc.iter().map(|(c, _)| c.as_str()).collect();
    let reg_ids: Vec<&str> = codes::ALL.iter().map(|c| c.id).collect();
    assert_eq!(
        doc_ids, reg_ids,
        "docs/language.md's table and the registry differ"
    );
    for ((id, title), code) in doc.iter().zip(codes::ALL) {
        assert_eq!(title, code.title, "title of {id}");
    }
}

#[test]
fn registry_ids_are_unique_sorted_and_complete() {
    for w in codes::ALL.windows(2) {
        assert!(w[0].id < w[1].id, "{} before {}", w[0].id, w[1].id);
    }
    for c in codes::ALL {
        assert!(is_code(c.id), "{}", c.id);
        assert!(!c.title.is_empty() && !c.help.is_empty(), "{}", c.id);
        assert_eq!(Code::from_id(c.id), Some(*c));
    }
    // built at run time: a literal here would be caught by the source scan below
    assert_eq!(Code::from_id(&format!("E{}", 9998)), None);
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        let name = e.file_name();
        if p.is_dir() {
            if name != "target" && !name.to_string_lossy().starts_with('.') {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every `"E0401"`-like string literal in the workspace's Rust sources (the
/// transitional string constructor accepts them) names a registered code.
#[test]
fn every_code_written_in_the_sources_is_registered() {
    let mut files = Vec::new();
    for d in ["crates", "src", "tests", "benches", "examples"] {
        rust_files(&root().join(d), &mut files);
    }
    assert!(
        files.len() > 20,
        "sources not found under {}",
        root().display()
    );
    let mut missing = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        let b = text.as_bytes();
        for i in 0..b.len().saturating_sub(6) {
            if b[i] == b'"' && b[i + 6] == b'"' {
                let s = &text[i + 1..i + 6];
                if is_code(s) && Code::from_id(s).is_none() {
                    missing.push(format!("{}: {s}", f.display()));
                }
            }
        }
    }
    assert!(missing.is_empty(), "unregistered codes: {missing:?}");
}
