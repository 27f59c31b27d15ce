//! Reading files and following imports.

use crate::ast;
use crate::diag::{codes, Diagnostic};
use crate::ir::{FileId, SourceMap, Span};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

pub(crate) struct LoadedFile {
    pub ast: ast::File,
    pub dir: PathBuf,
    pub id: FileId,
}

pub(crate) struct Loaded {
    pub sources: SourceMap,
    pub files: Vec<LoadedFile>,
    pub diags: Vec<Diagnostic>,
}

impl Loaded {
    /// The parsed files with the sources and the warnings, or, when a file
    /// could not be read or parsed, the sources and the diagnostics alone:
    /// elaborating a partial model would only add follow-up noise.
    #[allow(clippy::type_complexity)]
    pub(crate) fn parsed(
        self,
    ) -> Result<(Vec<LoadedFile>, SourceMap, Vec<Diagnostic>), (SourceMap, Vec<Diagnostic>)> {
        if self.files.is_empty() || self.diags.iter().any(|d| d.is_error()) {
            return Err((self.sources, self.diags));
        }
        Ok((self.files, self.sources, self.diags))
    }
}

/// Maximum import chain length.
pub const MAX_IMPORT_DEPTH: usize = 64;

/// Lexically normalise `a/b/../c` to `a/c` (keeps leading `..`).
pub(crate) fn normalize(p: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                _ => out.push(c),
            },
            _ => out.push(c),
        }
    }
    let mut r = PathBuf::new();
    for c in out {
        r.push(c.as_os_str());
    }
    r
}

fn key(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| normalize(p))
}

pub(crate) fn load(path: &Path, text: Option<String>, base_dir: Option<&Path>) -> Loaded {
    let mut l = Loaded {
        sources: SourceMap::default(),
        files: Vec::new(),
        diags: Vec::new(),
    };
    let text = match text {
        Some(t) => t,
        None => match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => {
                l.diags.push(Diagnostic::global(
                    codes::UNREADABLE_FILE,
                    format!("cannot read `{}`: {e}", path.display()),
                ));
                return l;
            }
        },
    };
    let dir = match base_dir {
        Some(d) => d.to_path_buf(),
        None => path.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let k = key(path);
    let mut seen = HashMap::new();
    seen.insert(k.clone(), 0usize);
    let mut stack = vec![(k, path.to_path_buf())];
    load_rec(&mut l, path.to_path_buf(), dir, text, &mut stack, &mut seen);
    l
}

fn load_rec(
    l: &mut Loaded,
    display: PathBuf,
    dir: PathBuf,
    text: String,
    stack: &mut Vec<(PathBuf, PathBuf)>,
    seen: &mut HashMap<PathBuf, usize>,
) {
    let id = l.sources.add(display, text);
    let (ast, d) = crate::parser::parse_file(&l.sources.get(id).text, id);
    l.diags.extend(d);
    let idx = l.files.len();
    l.files.push(LoadedFile {
        ast: ast::File::default(),
        dir: dir.clone(),
        id,
    });
    for st in &ast.stmts {
        let ast::StmtKind::Import { path, path_span } = &st.kind else {
            continue;
        };
        if path.is_empty() {
            continue;
        }
        let target = normalize(&dir.join(path));
        let k = key(&target);
        if let Some(pos) = stack.iter().position(|(sk, _)| *sk == k) {
            let mut chain: Vec<String> = stack[pos..]
                .iter()
                .map(|(_, d)| d.display().to_string())
                .collect();
            chain.push(target.display().to_string());
            l.diags.push(
                Diagnostic::error(
                    codes::IMPORT_CYCLE,
                    format!("import cycle: {}", chain.join(" → ")),
                    *path_span,
                )
                .with_label("this import closes the cycle")
                .with_help("move what both files need into a third file that both import"),
            );
            continue;
        }
        if seen.contains_key(&k) {
            continue;
        }
        if stack.len() >= MAX_IMPORT_DEPTH {
            l.diags.push(
                Diagnostic::error(
                    codes::IMPORTS_TOO_DEEP,
                    format!("imports nested too deeply (the limit is {MAX_IMPORT_DEPTH} files)"),
                    *path_span,
                )
                .with_label("import limit exceeded here"),
            );
            continue;
        }
        let text = match std::fs::read_to_string(&target) {
            Ok(t) => t,
            Err(_) => {
                let mut d = Diagnostic::error(
                    codes::IMPORT_NOT_FOUND,
                    format!("cannot find imported file `{path}`"),
                    *path_span,
                )
                .with_label("imported here")
                .with_note(format!("looked for `{}`", target.display()));
                d = d.with_help("import paths are relative to the importing file");
                l.diags.push(d);
                continue;
            }
        };
        seen.insert(k.clone(), l.files.len());
        stack.push((k, target.clone()));
        let tdir = target.parent().map(Path::to_path_buf).unwrap_or_default();
        load_rec(l, target, tdir, text, stack, seen);
        stack.pop();
    }
    if let Some(f) = l.files.get_mut(idx) {
        f.ast = ast;
    }
}

/// Span helper for diagnostics about a whole file (its first byte).
pub(crate) fn file_start(id: FileId) -> Span {
    Span::new(id, 0, 0)
}
