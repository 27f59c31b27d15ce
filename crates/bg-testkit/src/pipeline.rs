//! The compile pipeline as the tests run it: text or a file → flat model →
//! causal model → equation system (→ the direct evaluator), panicking with
//! the rendered diagnostics on the first stage that fails.

use std::path::{Path, PathBuf};

use bg_causality::CausalModel;
use bg_codegen::eval::Compiled;
use bg_codegen::EquationSystem;
use bg_lang::diag::{render, Diagnostic};
use bg_lang::ir::FlatModel;

/// The repository's root folder (the root package's `CARGO_MANIFEST_DIR`).
pub fn repo_root() -> PathBuf {
    let kit = Path::new(env!("CARGO_MANIFEST_DIR"));
    kit.ancestors()
        .nth(2)
        .expect("the test kit lives in crates/bg-testkit")
        .to_path_buf()
}

/// Elaborate a model file; a relative path is taken from the repository root.
pub fn load_file(path: impl AsRef<Path>) -> FlatModel {
    let (model, _) = bg_lang::load_file(&repo_root().join(path))
        .unwrap_or_else(|(s, d)| panic!("{}", render(&s, &d)));
    model
}

/// Elaborate model text named `name` (imports from `base`, else the current
/// folder).
pub fn load_str(name: &str, text: &str, base: Option<&Path>) -> FlatModel {
    let (model, _) =
        bg_lang::load_str(name, text, base).unwrap_or_else(|(s, d)| panic!("{}", render(&s, &d)));
    model
}

/// Causality and derivation of an elaborated model.
pub fn equations(model: &FlatModel) -> (CausalModel, EquationSystem) {
    let causal =
        bg_causality::assign(model).unwrap_or_else(|d| panic!("{}", render(&model.sources, &d)));
    let sys = bg_codegen::derive(model, &causal)
        .unwrap_or_else(|d| panic!("{}", render(&model.sources, &d)));
    (causal, sys)
}

/// The whole front half for a model file (relative to the repository root).
pub fn compile_file(path: impl AsRef<Path>) -> (FlatModel, CausalModel, EquationSystem) {
    let model = load_file(path);
    let (causal, sys) = equations(&model);
    (model, causal, sys)
}

/// The whole front half for model text named `name` (see [`load_str`]).
pub fn compile_str(
    name: &str,
    text: &str,
    base: Option<&Path>,
) -> (FlatModel, CausalModel, EquationSystem) {
    let model = load_str(name, text, base);
    let (causal, sys) = equations(&model);
    (model, causal, sys)
}

/// The equation system of a model file (relative to the repository root).
pub fn system_file(path: impl AsRef<Path>) -> EquationSystem {
    compile_file(path).2
}

/// The equation system of model text named `name`, without imports.
pub fn system_str(name: &str, text: &str) -> EquationSystem {
    compile_str(name, text, None).2
}

/// The direct evaluator of a model file (relative to the repository root).
pub fn evaluator_file(path: impl AsRef<Path>) -> Compiled {
    bg_codegen::eval::compile(&system_file(path))
}

/// The direct evaluator of model text named `name`, without imports.
pub fn evaluator_str(name: &str, text: &str) -> Compiled {
    bg_codegen::eval::compile(&system_str(name, text))
}

/// The stage of the pipeline that failed, in [`try_compile_str`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    FrontEnd,
    Causality,
    Derivation,
}

impl Stage {
    /// How the robustness checks name the stage.
    pub fn name(self) -> &'static str {
        match self {
            Stage::FrontEnd => "front end",
            Stage::Causality => "causality",
            Stage::Derivation => "derivation",
        }
    }
}

/// The front half for text that may be ill-formed (the robustness tests and
/// the fuzzers): the equation system, or the failing stage's diagnostics.
pub fn try_compile_str(
    name: &str,
    text: &str,
    base: Option<&Path>,
) -> Result<EquationSystem, (Stage, Vec<Diagnostic>)> {
    let (model, _) = bg_lang::load_str(name, text, base).map_err(|(_, d)| (Stage::FrontEnd, d))?;
    let causal = bg_causality::assign(&model).map_err(|d| (Stage::Causality, d))?;
    bg_codegen::derive(&model, &causal).map_err(|d| (Stage::Derivation, d))
}
