//! `bg-lang`: the front end of bgc.
//!
//! Takes `.bg` source text and hands on a [`ir::FlatModel`]: one bond graph
//! with components flattened, functions inlined, names resolved to indices,
//! parameters in SI units and every item carrying its source [`ir::Span`].
//!
//! Pipeline inside this crate: text → pest parse tree → [`ast`] (spans on
//! every node) → elaboration (imports, components, units, name resolution)
//! → [`ir::FlatModel`]. Problems are collected as [`diag::Diagnostic`]s;
//! the front end never panics and reports all the errors it can find.
//!
//! Limits (each reported as a diagnostic): expression nesting
//! [`parser::MAX_NESTING`] (256), component instance nesting
//! [`elab::MAX_INSTANCE_DEPTH`] (32), user function call nesting
//! [`elab::MAX_CALL_DEPTH`] (64), import chains [`load::MAX_IMPORT_DEPTH`] (64),
//! file sizes [`load::MAX_MODEL_BYTES`] (256 MiB) and [`load::MAX_TABLE_BYTES`] (64 MiB).

extern crate self as bg_lang;

pub mod ast;
pub mod builtins;
pub mod diag;
pub mod elab;
mod fmt;
pub mod ir;
pub mod load;
pub mod names;
pub mod params;
pub mod parser;
pub mod units;

use diag::{codes, Diagnostic};
use ir::{FlatModel, SourceMap};
use std::path::{Path, PathBuf};

pub use params::{eval_const, set_param};

/// The result of loading a model: the model and its warnings, or every
/// diagnostic (errors and warnings) with the sources to render them.
pub type LoadResult = Result<(FlatModel, Vec<Diagnostic>), (SourceMap, Vec<Diagnostic>)>;

/// What `bgc check` reports.
#[derive(Clone, Debug)]
pub struct CheckSummary {
    /// `"model"` or `"library"`.
    pub kind: String,
    /// For a model: the number of component instances (at every level).
    /// For a library: the number of components declared in the file.
    pub components: usize,
    /// Elements (non-junction nodes); for a library summed over its components.
    pub elements: usize,
    pub junctions: usize,
    pub bonds: usize,
    /// C + I elements + signal states.
    pub states_hint: usize,
    pub warnings: Vec<Diagnostic>,
    pub sources: SourceMap,
    /// For a model: the elaborated model (named as [`load_file`] names it;
    /// its sources are in `sources`), so that `bgc check` goes on to
    /// causality without elaborating the file a second time.
    pub model: Option<FlatModel>,
}

/// Run `f` on a thread with a large stack (deeply nested input must not
/// overflow the stack); falls back to the current thread.
fn big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Option<T> {
    match std::thread::Builder::new()
        .name("bg-lang".into())
        .stack_size(256 << 20)
        .spawn(f)
    {
        Ok(h) => h.join().ok(),
        Err(_) => None,
    }
}

fn internal_error() -> Diagnostic {
    Diagnostic::global(
        codes::INTERNAL_ERROR,
        "internal error in the bgc front end (please report this with the model)",
    )
}

fn split(diags: Vec<Diagnostic>) -> (bool, Vec<Diagnostic>) {
    let has_err = diags.iter().any(|d| d.is_error());
    (has_err, diags)
}

/// Statements from which [`drop_soon`] frees the syntax trees on a thread of
/// their own.
const DROP_APART: usize = 20_000;

/// Free the syntax trees once elaborated. A large model's (900,000
/// statements, 216 MB at 100,000 cells) takes 40-60 ms to free, page by
/// page: a thread of its own does it while the caller goes on (causality);
/// small ones, or if no thread can be started, here.
fn drop_soon(files: Vec<load::LoadedFile>) {
    let stmts: usize = files.iter().map(|f| f.ast.stmts.len()).sum();
    if stmts >= DROP_APART {
        // On failure the closure, and the trees with it, are dropped here.
        let _ = std::thread::Builder::new()
            .name("bg-lang-drop".into())
            .spawn(move || drop(files));
    }
}

/// A model's name: its file's, without the extension.
fn model_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

fn load_impl(path: PathBuf, text: Option<String>, base: Option<PathBuf>) -> LoadResult {
    let (files, sources, mut diags) = load::load(&path, text, base.as_deref()).parsed()?;
    if !elab::Elab::root_is_model(&files) {
        let span = load::file_start(0);
        let comps = elab::Elab::root_components(&files);
        let mut d = Diagnostic::error(
            codes::NO_MODEL,
            "this file is a library (only components and functions): there is no model to run",
            span,
        )
        .with_label("library");
        d = match comps.first() {
            Some(c) => d.with_help(format!(
                "check it with `bgc check`, or instantiate a component at the top level, e.g. `{} main`",
                c.name.name
            )),
            None => d.with_help("declare elements, junctions, bonds or component instances at the top level"),
        };
        diags.push(d);
        return Err((sources, diags));
    }
    let el = elab::Elab::new(&files, false);
    let out = el.run_model();
    drop_soon(files);
    diags.extend(out.diags);
    let mut model = out.model;
    model.name = model_name(&path);
    model.sources = sources;
    let (has_err, diags) = split(diags);
    if has_err {
        Err((model.sources, diags))
    } else {
        Ok((model, diags))
    }
}

/// Load, parse and elaborate a model file (and its imports).
pub fn load_file(path: &Path) -> LoadResult {
    let p = path.to_path_buf();
    big_stack(move || load_impl(p, None, None))
        .unwrap_or_else(|| Err((SourceMap::default(), vec![internal_error()])))
}

/// Like [`load_file`] for text held in memory (e.g. a model inside the proc
/// macro). `name` is shown in diagnostics; imports and table files are
/// relative to `base_dir` (the current directory when `None`).
pub fn load_str(name: &str, text: &str, base_dir: Option<&Path>) -> LoadResult {
    let p = PathBuf::from(name);
    let t = text.to_string();
    let b = Some(base_dir.map(Path::to_path_buf).unwrap_or_default());
    big_stack(move || load_impl(p, Some(t), b))
        .unwrap_or_else(|| Err((SourceMap::default(), vec![internal_error()])))
}

fn check_impl(path: PathBuf) -> Result<CheckSummary, (SourceMap, Vec<Diagnostic>)> {
    let (files, sources, mut diags) = load::load(&path, None, None).parsed()?;
    let count = |m: &FlatModel| {
        let elements = m.nodes.iter().filter(|n| !n.kind.is_junction()).count();
        let junctions = m.nodes.len() - elements;
        let states = m.nodes.iter().filter(|n| n.kind.is_storage()).count()
            + m.signals
                .iter()
                .filter(|s| matches!(s.kind, ir::SignalKind::State { .. }))
                .count();
        (elements, junctions, m.bonds.len(), states)
    };
    let summary = if elab::Elab::root_is_model(&files) {
        let out = elab::Elab::new(&files, false).run_model();
        diags.extend(out.diags);
        let (e, j, b, s) = count(&out.model);
        let mut model = out.model;
        model.name = model_name(&path);
        CheckSummary {
            kind: "model".into(),
            components: out.instances,
            elements: e,
            junctions: j,
            bonds: b,
            states_hint: s,
            warnings: Vec::new(),
            sources: SourceMap::default(),
            model: Some(model),
        }
    } else {
        let comps = elab::Elab::root_components(&files);
        // Global problems (duplicate components, ...) once.
        let mut sum = CheckSummary {
            kind: "library".into(),
            components: comps.len(),
            elements: 0,
            junctions: 0,
            bonds: 0,
            states_hint: 0,
            warnings: Vec::new(),
            sources: SourceMap::default(),
            model: None,
        };
        let mut first = true;
        for c in comps {
            let el = elab::Elab::new(&files, true);
            let out = el.run_component(c);
            let mut ds = out.diags;
            if !first {
                // collect_globals diagnostics repeat for every component.
                ds.retain(|d| {
                    d.code != codes::DUPLICATE_COMPONENT_OR_FUNCTION.id
                        && d.code != codes::IMPORTED_FILE_NOT_LIBRARY.id
                });
            }
            first = false;
            diags.extend(ds);
            let (e, j, b, s) = count(&out.model);
            sum.elements += e;
            sum.junctions += j;
            sum.bonds += b;
            sum.states_hint += s;
        }
        sum
    };
    let mut seen = std::collections::HashSet::new();
    diags.retain(|d| seen.insert((d.code, d.message.clone(), d.span)));
    let (has_err, diags) = split(diags);
    if has_err {
        return Err((sources, diags));
    }
    Ok(CheckSummary {
        warnings: diags,
        sources,
        ..summary
    })
}

/// Check a model or a library (each component elaborated on its own, with
/// its inputs as free signals).
pub fn check_file(path: &Path) -> Result<CheckSummary, (SourceMap, Vec<Diagnostic>)> {
    let p = path.to_path_buf();
    big_stack(move || check_impl(p))
        .unwrap_or_else(|| Err((SourceMap::default(), vec![internal_error()])))
}

/// `bgc fmt`: canonical formatting. Keeps every comment; idempotent. Fails
/// (with the syntax errors) on a file that does not parse.
pub fn format_source(text: &str) -> Result<String, Vec<Diagnostic>> {
    let (_, diags) = parser::parse_file(text, 0);
    if diags.iter().any(|d| d.is_error()) {
        return Err(diags);
    }
    fmt::format_checked(text).ok_or_else(|| {
        vec![Diagnostic::global(
            codes::INTERNAL_ERROR,
            "internal error: formatting would change more than whitespace; the file is left as it is (please report this with the file)",
        )]
    })
}

#[cfg(test)]
mod tests;
