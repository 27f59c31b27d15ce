//! Renderer-neutral diagnostics, shared by every stage of the compiler.
//!
//! Stages produce [`Diagnostic`]s with byte [`Span`]s; only the edge (the CLI,
//! the proc macro) renders them, through [`render`] (codespan-reporting), into
//! the `file:line:column` + caret form users see.

pub mod codes;

pub use codes::Code;

use crate::ir::{SourceMap, Span};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Severity {
    Error,
    Warning,
    Note,
}

/// A secondary label: another place that takes part in the problem.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Stable short code, e.g. `E0102`: the id of a [`Code`] of the
    /// registry ([`codes`]), listed in `docs/language.md`.
    pub code: &'static str,
    /// What is wrong, one line.
    pub message: String,
    /// Where; `None` only for problems that have no place in the source.
    pub span: Option<Span>,
    /// Text under the caret at `span`.
    pub label: String,
    pub labels: Vec<Label>,
    /// Extra facts (`= note: ...`).
    pub notes: Vec<String>,
    /// What to do about it (`= help: ...`).
    pub help: Option<String>,
}

impl Diagnostic {
    /// An error with code `code`, one of the registry's constants.
    pub fn error(code: Code, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Error,
            code: code.id,
            message: message.into(),
            span: Some(span),
            label: String::new(),
            labels: Vec::new(),
            notes: Vec::new(),
            help: None,
        }
    }
    /// A warning with code `code` (see [`Diagnostic::error`]).
    pub fn warning(code: Code, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message, span)
        }
    }
    /// An error with no source location (for example a file that cannot be read).
    pub fn global(code: Code, message: impl Into<String>) -> Self {
        Diagnostic {
            span: None,
            ..Diagnostic::error(code, message, Span::default())
        }
    }
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }
    pub fn with_secondary(mut self, span: Span, message: impl Into<String>) -> Self {
        self.labels.push(Label {
            span,
            message: message.into(),
        });
        self
    }
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
    /// The registry entry of this diagnostic's code.
    pub fn code_info(&self) -> Option<Code> {
        Code::from_id(self.code)
    }
}

/// Render diagnostics as plain text (no colour): the golden-file form.
pub fn render(sources: &SourceMap, diags: &[Diagnostic]) -> String {
    render_with(sources, diags, false)
}

/// Render diagnostics, with ANSI colour when `color` is set.
pub fn render_with(sources: &SourceMap, diags: &[Diagnostic], color: bool) -> String {
    use codespan_reporting::diagnostic as cd;
    use codespan_reporting::files::SimpleFiles;
    use codespan_reporting::term;

    let mut files = SimpleFiles::new();
    for f in &sources.files {
        files.add(f.path.display().to_string(), f.text.as_str());
    }
    let config = term::Config::default();
    let mut out = Vec::new();
    for d in diags {
        let sev = match d.severity {
            Severity::Error => cd::Severity::Error,
            Severity::Warning => cd::Severity::Warning,
            Severity::Note => cd::Severity::Note,
        };
        let mut cdiag = cd::Diagnostic::new(sev)
            .with_code(d.code)
            .with_message(&d.message);
        let mut labels = Vec::new();
        if let Some(s) = d.span {
            if (s.file as usize) < sources.files.len() {
                labels.push(
                    cd::Label::primary(s.file as usize, s.start as usize..s.end as usize)
                        .with_message(&d.label),
                );
            }
        }
        for l in &d.labels {
            if (l.span.file as usize) < sources.files.len() {
                labels.push(
                    cd::Label::secondary(
                        l.span.file as usize,
                        l.span.start as usize..l.span.end as usize,
                    )
                    .with_message(&l.message),
                );
            }
        }
        let mut notes: Vec<String> = d.notes.iter().map(|n| format!("note: {n}")).collect();
        if let Some(h) = &d.help {
            notes.push(format!("help: {h}"));
        }
        cdiag = cdiag.with_labels(labels).with_notes(notes);
        if color {
            let mut w = term::termcolor::Ansi::new(&mut out);
            let _ = term::emit_to_write_style(&mut w, &config, &files, &cdiag);
        } else {
            let mut w = term::termcolor::NoColor::new(&mut out);
            let _ = term::emit_to_write_style(&mut w, &config, &files, &cdiag);
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}
