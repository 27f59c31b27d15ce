//! Component instances: a component elaborated under a new scope, with its
//! parameter and input overrides.

use super::*;

impl<'a> Elab<'a> {
    pub(super) fn instantiate(
        &mut self,
        parent: usize,
        comp: &'a ast::Ident,
        name: &'a ast::Ident,
        args: &'a [ast::Arg],
        _doc: Option<&str>,
        stack: &mut Vec<String>,
    ) {
        let Some(&(_, c)) = self.components.get(comp.name.as_str()) else {
            self.poisoned
                .insert((parent, name.name.as_str().to_owned()));
            let names: Vec<&str> = self.components.keys().map(|s| s.as_str()).collect();
            let mut d = Diagnostic::error(
                codes::UNKNOWN_COMPONENT,
                format!("unknown component `{}`", comp.name),
                comp.span,
            )
            .with_label("no component with this name");
            d = match did_you_mean(&comp.name, names.iter().copied()) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help(
                    "declare it with `component NAME { ... }` or `import` the file that does",
                ),
            };
            self.err(d);
            return;
        };
        if stack.iter().any(|s| *s == comp.name) {
            let mut chain = stack.clone();
            chain.push(comp.name.as_str().to_owned());
            let d = Diagnostic::error(
                codes::RECURSIVE_COMPONENT,
                format!(
                    "component `{}` contains itself: {}",
                    comp.name,
                    chain.join(" → ")
                ),
                comp.span,
            )
            .with_label("recursive instance");
            self.err(d);
            return;
        }
        if stack.len() >= MAX_INSTANCE_DEPTH {
            let d = Diagnostic::error(
                codes::INSTANCES_TOO_DEEP,
                format!("instances nested too deeply (the limit is {MAX_INSTANCE_DEPTH} levels)"),
                name.span,
            );
            self.err(d);
            return;
        }
        let path = {
            let pp = self
                .scopes
                .get(parent)
                .map(|s| s.path.clone())
                .unwrap_or_default();
            join(&pp, &name.name)
        };
        let child = self.scopes.len();
        let comp_name = comp.name.as_str().to_owned();
        self.scopes
            .push(Scope::new(path, comp_name, &c.body, false));
        self.inst_count += 1;
        self.declare(parent, name, Entity::Instance(child));
        stack.push(comp.name.as_str().to_owned());
        self.declare_body(child, &c.body, stack);
        stack.pop();
        // Bind arguments.
        let mut seen: FxHashMap<&str, Span> = FxHashMap::default();
        for a in args {
            if let Some(prev) = seen.get(a.name.name.as_str()) {
                let d = Diagnostic::error(
                    codes::DUPLICATE_NAME,
                    format!("argument `{}` is given twice", a.name.name),
                    a.name.span,
                )
                .with_label("second value")
                .with_secondary(*prev, "first value");
                self.err(d);
                continue;
            }
            seen.insert(&a.name.name, a.name.span);
            let ent = self.ent(child, a.name.name.as_str());
            match ent {
                Some(Entity::Param(p)) => {
                    let declared = match self.param_sources.get(p.idx()) {
                        Some(ParamSource::Default { unit, .. }) => *unit,
                        _ => None,
                    };
                    if let Some(s) = self.param_sources.get_mut(p.idx()) {
                        *s = ParamSource::Override {
                            scope: parent,
                            expr: &a.value,
                            unit: a.unit.as_deref(),
                            declared,
                        };
                    }
                }
                Some(Entity::Signal(s))
                    if matches!(
                        self.signal_sources.get(s.idx()),
                        Some(SignalSource::Input { .. })
                    ) =>
                {
                    if let Some(SignalSource::Input { binding, .. }) =
                        self.signal_sources.get_mut(s.idx())
                    {
                        *binding = Some((parent, &a.value, a.unit.as_deref()));
                    }
                }
                _ => {
                    let cands = self.bindable(child);
                    let mut d = Diagnostic::error(
                        codes::UNKNOWN_INSTANCE_ARGUMENT,
                        format!(
                            "component `{}` has no parameter or input `{}`",
                            comp.name, a.name.name
                        ),
                        a.name.span,
                    )
                    .with_label("unknown argument");
                    if let Some(s) = did_you_mean(&a.name.name, cands.iter().map(|s| s.as_str())) {
                        d = d.with_help(format!("did you mean `{s}`?"));
                    } else if !cands.is_empty() {
                        d = d.with_note(format!(
                            "`{}` takes: {}",
                            comp.name,
                            cands
                                .iter()
                                .map(|c| format!("`{c}`"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ));
                    }
                    self.err(d);
                }
            }
        }
        // Unbound inputs.
        let order = self
            .scopes
            .get(child)
            .map(|s| s.names.order().to_vec())
            .unwrap_or_default();
        for n in order {
            let Some((Entity::Signal(s), sp)) = self
                .scopes
                .get(child)
                .and_then(|sc| sc.names.get(n))
                .copied()
            else {
                continue;
            };
            if let Some(SignalSource::Input { binding: None, .. }) =
                self.signal_sources.get(s.idx())
            {
                let d = Diagnostic::error(
                    codes::UNBOUND_INPUT,
                    format!(
                        "input `{n}` of `{}` is not bound in instance `{}`",
                        comp.name, name.name
                    ),
                    name.span,
                )
                .with_label(format!("`{n}` needs a value"))
                .with_secondary(sp, "input declared here")
                .with_help(format!(
                    "bind it when instantiating: `{} {}({n} = ...)`",
                    comp.name, name.name
                ));
                self.err(d);
            }
        }
    }

    pub(super) fn bindable(&self, scope: usize) -> Vec<String> {
        let Some(sc) = self.scopes.get(scope) else {
            return Vec::new();
        };
        sc.names
            .order()
            .iter()
            .filter(|n| match sc.names.get(n).map(|x| x.0) {
                Some(Entity::Param(_)) => true,
                Some(Entity::Signal(s)) => matches!(
                    self.signal_sources.get(s.idx()),
                    Some(SignalSource::Input { .. })
                ),
                _ => false,
            })
            .map(|n| n.to_string())
            .collect()
    }
}
