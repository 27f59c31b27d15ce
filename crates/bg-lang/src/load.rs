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

/// The largest model file (or import) read: 256 MiB.
pub const MAX_MODEL_BYTES: u64 = 256 << 20;

/// The largest table file read: 64 MiB.
pub const MAX_TABLE_BYTES: u64 = 64 << 20;

/// Why a file was not read as text.
#[derive(Debug)]
pub enum ReadError {
    /// No such file (or a symlink to one that is missing).
    NotFound,
    /// A folder.
    Folder,
    /// A device, FIFO or socket: what it is.
    NotRegular(&'static str),
    /// A symlink that leads back to itself.
    LinkLoop,
    /// Larger than the limit (bytes): its size, when known.
    TooLarge(Option<u64>, u64),
    /// Not UTF-8 text, or with NUL bytes.
    NotText,
    /// Any other error of the system.
    Io(std::io::Error),
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mib = |b: u64| b as f64 / f64::from(1u32 << 20);
        match self {
            ReadError::NotFound => write!(f, "no such file"),
            ReadError::Folder => write!(f, "it is a folder, not a file"),
            ReadError::NotRegular(what) => write!(f, "not a regular file ({what})"),
            ReadError::LinkLoop => write!(f, "a symbolic link that leads back to itself"),
            ReadError::TooLarge(Some(n), max) => write!(
                f,
                "{:.1} MiB, more than the limit of {:.0} MiB",
                mib(*n),
                mib(*max)
            ),
            ReadError::TooLarge(None, max) => {
                write!(f, "more than the limit of {:.0} MiB", mib(*max))
            }
            ReadError::NotText => write!(f, "not a text file (not UTF-8, or with NUL bytes)"),
            ReadError::Io(e) => write!(f, "{e}"),
        }
    }
}

/// What a file that is not regular is.
#[cfg(unix)]
fn special_kind(ft: std::fs::FileType) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    Some(if ft.is_fifo() {
        "a FIFO"
    } else if ft.is_char_device() {
        "a character device"
    } else if ft.is_block_device() {
        "a block device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        return None;
    })
}

#[cfg(not(unix))]
fn special_kind(_: std::fs::FileType) -> Option<&'static str> {
    None
}

/// [`read_raw`] without a leading byte-order mark: the one reader of model
/// files, imports and tables.
pub fn read_text(path: &Path, limit: u64, fifo: bool) -> Result<String, ReadError> {
    let mut text = read_raw(path, limit, fifo)?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// Read a text file of at most `limit` bytes: a regular file, or (with
/// `fifo`, the model file given on the command line: `bgc run <(...)`) a
/// FIFO, read once. Anything else (a folder, a device, a symlink loop) is
/// refused before it is opened, and content that is not text is not kept.
pub fn read_raw(path: &Path, limit: u64, fifo: bool) -> Result<String, ReadError> {
    use std::io::Read;
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) => {
            let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
            return Err(match e.kind() {
                std::io::ErrorKind::NotFound => ReadError::NotFound,
                _ if link => ReadError::LinkLoop,
                _ => ReadError::Io(e),
            });
        }
    };
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(ReadError::Folder);
    }
    if !ft.is_file() {
        let what = special_kind(ft).unwrap_or("not a file");
        if !(fifo && what == "a FIFO") {
            return Err(ReadError::NotRegular(what));
        }
    } else if meta.len() > limit {
        return Err(ReadError::TooLarge(Some(meta.len()), limit));
    }
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    let mut bytes = Vec::new();
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge(None, limit));
    }
    if bytes.contains(&0) {
        return Err(ReadError::NotText);
    }
    String::from_utf8(bytes).map_err(|_| ReadError::NotText)
}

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
        None => match read_text(path, MAX_MODEL_BYTES, true) {
            Ok(t) => t,
            Err(e) => {
                let code = match e {
                    ReadError::NotFound | ReadError::Io(_) => codes::UNREADABLE_FILE,
                    _ => codes::NOT_A_MODEL_FILE,
                };
                l.diags.push(Diagnostic::global(
                    code,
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
            l.diags.push(
                Diagnostic::error(
                    codes::IMPORT_NOT_BG,
                    "`import \"\"` names no file",
                    *path_span,
                )
                .with_label("an empty path")
                .with_help("name the `.bg` file to import, e.g. `import \"lib/valves.bg\"`"),
            );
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
        if target.extension().is_none_or(|e| e != "bg") {
            l.diags.push(
                Diagnostic::error(
                    codes::IMPORT_NOT_BG,
                    format!("`import \"{path}\"`: imports name `.bg` model files"),
                    *path_span,
                )
                .with_label("not a .bg file")
                .with_help("a table file is read with `table NAME = \"FILE.csv\"`"),
            );
            continue;
        }
        let text = match read_text(&target, MAX_MODEL_BYTES, false) {
            Ok(t) => t,
            Err(ReadError::NotFound) => {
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
            Err(e) => {
                l.diags.push(
                    Diagnostic::error(
                        codes::NOT_A_MODEL_FILE,
                        format!("cannot read imported file `{path}`: {e}"),
                        *path_span,
                    )
                    .with_label("imported here")
                    .with_note(format!("read `{}`", target.display())),
                );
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
