//! The whole pipeline in one place, and the build-script API.
//!
//! [`pipeline_file`] / [`pipeline_str`] run front end → causality →
//! derivation (the CLI, the proc macro and build scripts share them);
//! [`generate`] adds Rust emission; [`compile`] / [`compile_or_exit`] are for
//! `build.rs`:
//!
//! ```text
//! // build.rs
//! fn main() {
//!     bg_codegen::build::compile_or_exit("models/pendulum.bg");
//! }
//! // src/lib.rs:
//! // mod pendulum { include!(concat!(env!("OUT_DIR"), "/pendulum.rs")); }
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use bg_causality::CausalModel;
use bg_lang::diag::{self, Diagnostic};
use bg_lang::ir::{FlatModel, SourceMap};

use crate::rust::{emit, EmitOptions};
use crate::system::EquationSystem;

/// A model taken through the pipeline.
#[derive(Clone, Debug)]
pub struct Pipeline {
    /// The elaborated model; `model.sources` holds every file read.
    pub model: FlatModel,
    /// The causality assignment.
    pub causal: CausalModel,
    /// The derived equations.
    pub system: EquationSystem,
    /// Warnings from every stage (render them with `model.sources`).
    pub warnings: Vec<Diagnostic>,
}

impl Pipeline {
    /// The sources read (the model and all its imports).
    pub fn sources(&self) -> &SourceMap {
        &self.model.sources
    }
    /// Paths of every file read (the model and all its imports).
    pub fn files(&self) -> Vec<PathBuf> {
        self.model
            .sources
            .files
            .iter()
            .map(|f| f.path.clone())
            .collect()
    }
}

/// Errors of a pipeline run: the sources read so far and the diagnostics.
pub type PipelineError = (SourceMap, Vec<Diagnostic>);

fn finish(
    loaded: Result<(FlatModel, Vec<Diagnostic>), PipelineError>,
) -> Result<Pipeline, PipelineError> {
    let (model, mut warnings) = loaded?;
    let causal = match bg_causality::assign(&model) {
        Ok(c) => c,
        Err(d) => return Err((model.sources, d)),
    };
    let system = match crate::derive(&model, &causal) {
        Ok(s) => s,
        Err(d) => return Err((model.sources, d)),
    };
    warnings.retain(|d| !d.is_error());
    Ok(Pipeline {
        model,
        causal,
        system,
        warnings,
    })
}

/// Load, check, assign causality and derive the equations of a model file.
pub fn pipeline_file(path: &Path) -> Result<Pipeline, PipelineError> {
    finish(bg_lang::load_file(path))
}

/// Like [`pipeline_file`] for source text in memory; `name` is shown in
/// diagnostics, imports resolve against `base_dir`.
pub fn pipeline_str(
    name: &str,
    text: &str,
    base_dir: Option<&Path>,
) -> Result<Pipeline, PipelineError> {
    finish(bg_lang::load_str(name, text, base_dir))
}

/// Render diagnostics with file paths shown relative to `base` where they
/// lie under it (stable text for build logs and compile errors).
pub fn render_relative(sources: &SourceMap, diags: &[Diagnostic], base: Option<&Path>) -> String {
    let Some(base) = base else {
        return diag::render(sources, diags);
    };
    let mut s = sources.clone();
    for f in &mut s.files {
        if let Ok(rel) = f.path.strip_prefix(base) {
            f.path = rel.to_path_buf();
        }
    }
    diag::render(&s, diags)
}

/// Generated Rust for a model file and the files read; on failure the
/// rendered diagnostics. The `@generated` header names `path` as given.
pub fn generate(path: impl AsRef<Path>) -> Result<(String, Vec<PathBuf>), String> {
    let path = path.as_ref();
    generate_with(path, &path.display().to_string(), None)
}

/// [`generate`] with the name used in the header and a base directory for
/// the paths in diagnostics.
pub fn generate_with(
    path: &Path,
    display: &str,
    base: Option<&Path>,
) -> Result<(String, Vec<PathBuf>), String> {
    match pipeline_file(path) {
        Ok(p) => {
            let opts = EmitOptions {
                source: Some(display.replace('\\', "/")),
                ..EmitOptions::default()
            };
            Ok((emit(&p.system, &opts), p.files()))
        }
        Err((sources, diags)) => Err(render_relative(&sources, &diags, base)),
    }
}

/// Why [`compile`] failed.
#[derive(Debug)]
pub enum BuildError {
    /// `CARGO_MANIFEST_DIR` or `OUT_DIR` is not set (not run by cargo).
    Env(&'static str),
    /// The model has errors: the rendered diagnostics.
    Model(String),
    /// Writing the generated file failed.
    Io(PathBuf, std::io::Error),
}

impl fmt::Display for BuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BuildError::Env(v) => write!(
                f,
                "environment variable {v} is not set (run from a cargo build script)"
            ),
            BuildError::Model(d) => f.write_str(d),
            BuildError::Io(p, e) => write!(f, "cannot write {}: {e}", p.display()),
        }
    }
}

impl std::error::Error for BuildError {}

/// For build scripts: compile the model at `path` (relative to
/// `CARGO_MANIFEST_DIR`) into `$OUT_DIR/<stem>.rs`, print
/// `cargo:rerun-if-changed` for it and every import and `cargo:warning` for
/// each warning; returns the written file.
///
/// # Errors
/// [`BuildError::Env`] outside a cargo build script, [`BuildError::Model`]
/// with the rendered diagnostics when the model has errors,
/// [`BuildError::Io`] when the file cannot be written.
///
/// # Example
///
/// ```no_run
/// // in build.rs's `fn main`: a broken model fails the build with its diagnostics
/// if let Err(e) = bg_codegen::build::compile("models/msd.bg") {
///     eprintln!("{e}");
///     std::process::exit(1);
/// }
/// ```
///
/// and in the crate (which depends on `bg-runtime`):
///
/// ```ignore
/// mod msd {
///     include!(concat!(env!("OUT_DIR"), "/msd.rs"));
/// }
/// use bg_runtime::Model as _;
/// let model = msd::Model::default(); // see `bg_codegen::rust::emit` for its items
/// assert_eq!(model.n_states(), 2);
/// ```
pub fn compile(path: impl AsRef<Path>) -> Result<PathBuf, BuildError> {
    let manifest = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .ok_or(BuildError::Env("CARGO_MANIFEST_DIR"))?;
    let out_dir = std::env::var_os("OUT_DIR")
        .map(PathBuf::from)
        .ok_or(BuildError::Env("OUT_DIR"))?;
    compile_into(path.as_ref(), &manifest, &out_dir)
}

/// [`compile`] with explicit directories (for tests and custom layouts).
///
/// # Errors
/// As [`compile`], but never [`BuildError::Env`].
///
/// # Example
///
/// ```
/// let dir = std::env::temp_dir().join(format!("bg-codegen-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// std::fs::write(
///     dir.join("msd.bg"),
///     "param m = 2 [kg]\nparam k = 800 [N/m]\n1 v\nI mass = m\nC spring = 1 / k\n\
///      v -> mass\nv -> spring\noutput x = q(spring)\n",
/// )
/// .unwrap();
/// let out = bg_codegen::build::compile_into("msd.bg".as_ref(), &dir, &dir).unwrap();
/// assert_eq!(out, dir.join("msd.rs"));
/// let code = std::fs::read_to_string(&out).unwrap();
/// assert!(code.contains("pub const N_STATES: usize = 2;"));
/// # std::fs::remove_dir_all(&dir).ok();
/// ```
pub fn compile_into(path: &Path, manifest: &Path, out_dir: &Path) -> Result<PathBuf, BuildError> {
    let full = manifest.join(path);
    println!("cargo:rerun-if-changed={}", full.display());
    let p = match pipeline_file(&full) {
        Ok(p) => p,
        Err((sources, diags)) => {
            for f in &sources.files {
                println!(
                    "cargo:rerun-if-changed={}",
                    manifest.join(&f.path).display()
                );
            }
            return Err(BuildError::Model(render_relative(
                &sources,
                &diags,
                Some(manifest),
            )));
        }
    };
    for f in p.files() {
        println!("cargo:rerun-if-changed={}", manifest.join(f).display());
    }
    if !p.warnings.is_empty() {
        let text = render_relative(p.sources(), &p.warnings, Some(manifest));
        for line in text.lines() {
            println!("cargo:warning={line}");
        }
    }
    let opts = EmitOptions {
        source: Some(path.display().to_string().replace('\\', "/")),
        ..EmitOptions::default()
    };
    let code = emit(&p.system, &opts);
    let stem = path
        .file_stem()
        .map_or_else(|| "model".to_string(), |s| s.to_string_lossy().into_owned());
    let out = out_dir.join(format!("{stem}.rs"));
    // write only when changed, so dependants are not rebuilt needlessly
    if std::fs::read_to_string(&out).ok().as_deref() != Some(code.as_str()) {
        std::fs::write(&out, code).map_err(|e| BuildError::Io(out.clone(), e))?;
    }
    Ok(out)
}

/// [`compile`], printing the diagnostics to stderr and exiting with status 1
/// on failure (what a build script wants).
pub fn compile_or_exit(path: impl AsRef<Path>) -> PathBuf {
    match compile(path) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1)
        }
    }
}
