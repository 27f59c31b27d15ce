//! The registry of diagnostic codes: every code the compiler emits, with
//! its title (as docs/language.md lists it) and a general help line. A
//! [`Diagnostic`](super::Diagnostic) is made from one of these constants, so
//! an unregistered code cannot be emitted.

/// A diagnostic code: its id (`E0401`), title and help line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Code {
    /// The stable short id shown in brackets, e.g. `E0401`.
    pub id: &'static str,
    /// What the code means, one line (docs/language.md's table).
    pub title: &'static str,
    /// What to do about it, in general (call sites may say more).
    pub help: &'static str,
}

impl Code {
    /// The registry entry for `id`, if registered.
    pub fn from_id(id: &str) -> Option<Code> {
        ALL.iter().copied().find(|c| c.id == id)
    }
}

impl std::fmt::Display for Code {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id)
    }
}

macro_rules! codes {
    ($($name:ident = $id:literal, $title:literal, $help:literal;)*) => {
        $(
            #[doc = concat!("`", $id, "`: ", $title)]
            pub const $name: Code = Code { id: $id, title: $title, help: $help };
        )*
        /// Every registered code, in order of id.
        pub const ALL: &[Code] = &[$($name),*];
    };
}

codes! {
    SYNTAX_ERROR = "E0001", "syntax error (expected ..., found ...)", "check the statement against the grammar in docs/language.md";
    UNTERMINATED_STRING = "E0002", "unterminated string", "close the string with `\"` on the same line";
    INVALID_NUMBER = "E0003", "invalid number", "write numbers as `12`, `0.5`, `1e-3` or `2.5E6`";
    UNCLOSED_COMPONENT = "E0004", "unclosed `{` of a component", "close the component with `}`";
    NESTING_LIMIT = "E0005", "nesting limit (expressions 256, function calls 64)", "split the expression with intermediate `param`s, `signal`s or functions";
    UNEXPECTED_CLOSE_BRACE = "E0006", "unexpected `}`", "remove the `}` or the statement that closed the block early";
    NESTED_COMPONENT = "E0007", "component declared inside a component", "declare components at the top level of a file";
    UNREADABLE_FILE = "E0100", "cannot read the file", "check the path and the file's permissions";
    IMPORT_NOT_FOUND = "E0101", "imported file not found", "import paths are relative to the importing file";
    IMPORT_CYCLE = "E0102", "import cycle", "move what both files need into a third file";
    IMPORTS_TOO_DEEP = "E0103", "imports nested too deeply", "import chains are at most 64 files";
    IMPORTED_FILE_NOT_LIBRARY = "E0104", "an imported file declares more than components and functions", "move the statement into a component, or into the model file that imports this one";
    NO_MODEL = "E0105", "the file is a library, there is no model to run", "add elements, junctions and bonds at the top level, or check it with `bgc check`";
    NOT_A_MODEL_FILE = "E0106", "a file not read as a model or table (a folder, device, FIFO, symlink loop, too large, not text)", "name a regular text file (model files at most 256 MiB, table files 64 MiB)";
    IMPORT_NOT_BG = "E0107", "an import that does not name a `.bg` file", "import `.bg` model files; tables are read with `table NAME = \"FILE.csv\"`";
    DUPLICATE_COMPONENT_OR_FUNCTION = "E0201", "component or function declared twice", "rename one of the declarations";
    DUPLICATE_NAME = "E0202", "name (or argument, output) declared twice", "names in one component (or at the top level) must be unique";
    RESERVED_NAME = "E0203", "reserved name (`t`, `pi`)", "choose another name";
    RESERVED_FUNCTION_NAME = "E0204", "reserved function name", "built-in function names cannot be declared again; choose another name";
    UNKNOWN_NAME = "E0300", "unknown name, node or table", "declare the name before use, or check its spelling";
    UNKNOWN_FUNCTION = "E0301", "unknown function", "see the built-in functions in docs/language.md, or declare it with `fn`";
    UNKNOWN_COMPONENT = "E0302", "unknown component", "declare the component, or import the file that declares it";
    UNKNOWN_INSTANCE_ARGUMENT = "E0303", "unknown instance argument", "an instance may set the component's parameters and inputs only";
    UNBOUND_INPUT = "E0304", "unbound input", "give the input a value in the instance's arguments";
    BUILTIN_ARITY = "E0305", "wrong number of arguments (built-in, sensor, `table`)", "see the function's signature in docs/language.md";
    RECURSIVE_COMPONENT = "E0306", "component contains itself", "a component cannot contain an instance of itself, directly or not";
    INSTANCES_TOO_DEEP = "E0307", "instances nested too deeply", "instances nest at most 32 levels";
    FUNCTION_ARITY = "E0308", "wrong number of arguments (user function)", "call the function with as many arguments as it declares";
    RECURSIVE_FUNCTION = "E0309", "recursive function", "functions are inlined: they cannot call themselves, directly or not";
    FUNCTION_READS_OUTSIDE = "E0310", "a function body reads something other than its arguments and parameters", "pass the value as an argument";
    NOT_A_VALUE = "E0311", "a node, instance or table used as a value", "read a node's variable with a sensor, e.g. `e(n)` or `f(n)`";
    CONSTANT_READS_DYNAMIC = "E0320", "a constant (parameter, initial value, table point, sim setting) reads a signal, node or time", "constants are computed before the simulation: use a `signal` for values that change";
    PARAMETER_CYCLE = "E0321", "parameters defined in a cycle", "define one of the parameters by a number";
    SIGNAL_IN_NON_MODULATED = "E0330", "non-modulated element with a signal", "use the modulated kind (`MSe`, `MSf`, `MR`, `MTF`, `MGY`)";
    LAW_VARIABLE_NOT_OF_KIND = "E0331", "law gives a variable the element kind does not have", "see the laws each element kind takes in docs/language.md";
    LAW_WRONG_OWN_VARIABLE = "E0332", "law uses the wrong own variable", "a law gives one of the element's own variables in terms of the other";
    DUPLICATE_LAW = "E0333", "two laws (or two initial values)", "give one law (and one initial value) per element";
    INIT_NOT_ALLOWED = "E0334", "`init` not allowed for this element/variable", "initial values are for the state of a C (`q`) or an I (`p`)";
    MISSING_LAW = "E0335", "element without a law", "give the element a value or a law block";
    ONE_PORT_BOND_COUNT = "E0340", "one-port element without exactly one bond", "connect the element with exactly one bond";
    TWO_PORT_BOND_COUNT = "E0341", "TF/GY without one bond in and one out", "connect a TF or GY with one bond in and one bond out";
    DOMAIN_CONFLICT = "E0342", "conflicting domains on connected ports", "connected ports must be of one physical domain";
    PORT_DOMAIN_MISMATCH = "E0343", "bond between ports of different domains", "bond ports of the same domain, or put a TF/GY between domains";
    BOND_TO_MISSING_PORT = "E0344", "bond to a missing port or to an inner node of an instance", "bond to one of the instance's ports";
    BOND_TO_NON_NODE = "E0345", "bond to something that is not a node", "bonds connect elements, junctions and ports";
    BOND_TO_INSTANCE = "E0346", "bond to an instance instead of one of its ports", "name the port, e.g. `inst.port`";
    SELF_BOND = "E0347", "bond from a node to itself", "a bond connects two different nodes";
    UNKNOWN_DOMAIN = "E0350", "unknown port domain", "the domains are hydraulic, translational, rotational and electrical";
    PORT_ON_TWO_PORT = "E0351", "port names a two-port element", "a port names a junction or a one-port element";
    MISPLACED_STATEMENT = "E0352", "`input`/`port` at the top level, `sim` inside a component", "`input` and `port` belong in components, `sim` at the top level of a model";
    SENSOR_NOT_NODE = "E0360", "sensor argument is not a node name", "a sensor takes the name of an element or a junction";
    SENSOR_ON_TWO_PORT = "E0361", "sensor on a two-port element", "sense the junction or element on either side of the TF/GY";
    AMBIGUOUS_SENSOR = "E0362", "ambiguous sensor on a junction", "sense the junction's common variable only, or an element beside it";
    DER_OF_NON_STATE = "E0370", "`der()` of a non-state (or `der` inside an expression)", "`der(x) = ...` is a statement for a `state x`";
    DUPLICATE_DER = "E0371", "two `der` equations for one state", "give one `der` equation per state";
    STATE_WITHOUT_DER = "E0372", "state without `der`", "add `der(x) = ...` for the state";
    SIGNAL_CYCLE = "E0380", "cyclic algebraic signals", "break the cycle with a `state`";
    UNKNOWN_SIM_SETTING = "E0390", "unknown `sim` setting", "see the `sim` settings in docs/language.md";
    DUPLICATE_SIM_SETTING = "E0391", "`sim` setting (or block) given twice", "give each setting (and the `sim` block) once";
    INVALID_SIM_VALUE = "E0392", "invalid `sim` value", "see the values each `sim` setting takes in docs/language.md";
    TABLE_NOT_INCREASING = "E0395", "table x not strictly increasing", "sort the points by x and remove repeated x values";
    TABLE_FILE_NOT_FOUND = "E0396", "table file not found", "table file paths are relative to the model file";
    TABLE_FILE_BAD_LINE = "E0397", "bad line in a table file", "each line of a table file holds two numbers, x and y";
    EMPTY_TABLE = "E0398", "empty table", "give the table at least one point";
    UNIT_MISMATCH = "E0401", "unit mismatch between operands", "both operands must have the same dimension";
    TRANSCENDENTAL_NOT_DIMENSIONLESS = "E0402", "argument of a transcendental function not dimensionless", "divide the argument by a value of its unit";
    DECLARED_UNIT_MISMATCH = "E0403", "unit mismatch between a declared unit and a value", "make the value's dimension match the declared unit";
    LAW_UNIT_MISMATCH = "E0404", "unit mismatch in an element law or initial value", "make the law's dimension match the variable it gives";
    RATIO_UNIT_MISMATCH = "E0405", "unit mismatch in a TF/GY ratio", "the ratio's unit is the quotient of the two ports' efforts (TF) or effort over flow (GY)";
    DER_UNIT_MISMATCH = "E0406", "unit mismatch in `der(x) = ...`", "`der(x)` is in the unit of `x` per second";
    UNKNOWN_UNIT = "E0410", "unknown unit or bad unit syntax", "see the units in docs/language.md";
    INIT_NOT_CONVERTIBLE = "E0501", "an initial value that cannot be converted (law gives the other variable)", "give the initial value of the variable the law takes";
    INIT_NOT_APPLICABLE = "E0502", "`init` of a variable that does not apply", "remove the `init`";
    SELF_DEPENDENT_SIGNAL = "E0503", "signal that depends on itself", "break the dependency with a `state`";
    LAW_INPUT_NOT_AVAILABLE = "E0504", "a law that reads a variable it cannot have as input", "write the law in the other causality, or change the graph's causality";
    RETIRED_DERIVATION_ARITY = "E0505", "(no longer emitted: elaboration refuses it as E0305)", "not emitted any more: see E0305";
    RETIRED_DERIVATION_AMBIGUOUS_SENSOR = "E0506", "(no longer emitted: elaboration refuses it as E0362)", "not emitted any more: see E0362";
    RETIRED_DERIVATION_SENSOR_ON_TWO_PORT = "E0507", "(no longer emitted: elaboration refuses it as E0361)", "not emitted any more: see E0361";
    MISSING_MODULUS = "E0508", "TF/GY without a modulus", "give the TF/GY its ratio";
    STORAGE_WITHOUT_STATE = "E0509", "storage element giving a variable without a state", "give the storage element a law of its state (`q` for a C, `p` for an I)";
    UNSUPPORTED_LAW = "E0510", "unsupported law", "see the laws the derivation supports in docs/language.md";
    JUNCTION_UNDETERMINED = "E0511", "junction with no bond bringing its effort/flow", "connect a bond that brings the junction's common variable";
    SOURCE_ASKED_OTHER_VARIABLE = "E0512", "a source asked for the variable it does not impose", "a source imposes its own variable only: check the causality around it";
    LOOP_THROUGH_DERIVATIVE_STORAGE = "E0520", "algebraic loop through a storage element in derivative causality", "add a compliance or an inertance that breaks the loop";
    LOOP_UNDETERMINED = "E0521", "a loop equation that does not determine its unknown", "check the loop's laws: the unknown must appear in its equation";
    RETIRED_COUPLED_LOOPS = "E0522", "(no longer emitted: coupled nonlinear loops are solved as one block, see \"Algebraic loops\")", "not emitted any more: coupled nonlinear loops are solved as one block";
    DERIVATIVE_CAUSALITY_FED_BY_LOOP = "E0523", "derivative causality fed by an algebraic loop", "add a compliance or an inertance that breaks the loop";
    NONLINEAR_ACCELERATIONS = "E0525", "accelerations entering nonlinearly through derivative causality", "make the laws on the path linear, or add a compliance or an inertance";
    BOND_TO_MISSING_NODE = "E0600", "bond to a node that does not exist (internal)", "this is a bug in bgc: please report it with the model";
    WRONG_BOND_COUNT = "E0601", "element with the wrong number of bonds (causality)", "connect the element with the bonds its kind takes";
    ELEMENT_WITHOUT_BOND = "E0602", "element without a bond (causality)", "connect the element, or remove it";
    TWO_PORT_SAME_DIRECTION = "E0603", "both bonds of a TF/GY in the same direction", "one bond of a TF/GY points in, the other out";
    CAUSALITY_SELF_BOND = "E0604", "bond from a node to itself (causality)", "a bond connects two different nodes";
    CAUSAL_CONFLICT = "E0610", "causal conflict (two sources impose the same variable, ...)", "remove one of the sources, or put an element between them";
    FORCED_STROKE_CONFLICT = "E0611", "causal conflict with a forced stroke", "remove the forced stroke, or change the graph around it";
    NO_CAUSAL_ASSIGNMENT = "E0613", "no causal assignment exists", "check the sources and the storage elements around the conflict";
    CAUSALITY_DEAD_END = "E0614", "the causality search reached a dead end", "check the sources and the storage elements around the conflict";
    ZERO_COMPLIANCE = "E0701", "a linear C of zero compliance (a chamber of zero volume)", "give the C a nonzero compliance";
    ZERO_INERTANCE = "E0702", "a linear I of zero inertance (zero mass)", "give the I a nonzero inertance";
    NEGATIVE_STORAGE = "E0703", "a negative compliance or inertance", "compliances and inertances are positive";
    DIVISION_BY_ZERO = "E0704", "a division by a parameter-only value that is zero (in a law, signal, output, initial value)", "check the parameter values (after `--set`)";
    NON_FINITE_CONSTANT = "E0705", "a parameter-only part of a law that is not a finite number (`sqrt` of a negative, `ln(0)`, ...)", "check the parameter values (after `--set`)";
    ZERO_RATIO = "E0706", "a TF/GY ratio of zero", "give the TF/GY a nonzero ratio";
    R_LAW_NOT_INVERTIBLE = "E0707", "an R law that cannot be evaluated in the causality required (`{ f = Q0 }` asked for its effort)", "write the R's law in the causality the graph gives it";
    INTERNAL_ERROR = "E0999", "internal error", "this is a bug in bgc: please report it with the model";
    RATIO_LOOKS_INVERTED = "W0001", "TF/GY ratio looks inverted", "a TF's ratio is the first port's effort over the second's";
    JUNCTION_WITHOUT_BONDS = "W0002", "junction without bonds", "connect the junction, or remove it";
    NON_FINITE_PARAMETER = "W0003", "parameter is not a finite number", "check the parameter's definition and values";
    SINGLE_BOND_JUNCTION = "W0601", "junction with a single bond", "a junction with one bond does nothing: connect more, or remove it";
    NO_STORAGE_NO_SOURCE = "W0602", "part of the graph with no storage element and no source", "this part of the graph has no dynamics: connect it, or remove it";
    INIT_IN_DERIVATIVE_CAUSALITY = "W0603", "`init` of a storage element in derivative causality (not used)", "set the initial value on the states it follows from, or remove the `init`";
}
