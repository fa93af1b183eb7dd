//! Systems written in a world file (`system.kind = "expression"`, issue 31): named states,
//! inputs and parameters, and f as one expression per state component, for example
//! `f = ["x2", "-m * sin(x1) - l * x2 + u"]`.
//!
//! `parse.rs` reads one component (the grammar is in its doc); `program.rs` compiles all of them
//! to one flat program, evaluated in `f64` for the vector field, in intervals with outward
//! rounding for enclosures of f, and in intervals with forward-mode derivatives for enclosures of
//! the Jacobian, from which a sound growth bound is read; `kernel.rs` specialises the `f64`
//! program to one input for the abstraction's flows, and `lanes.rs` runs it on several states at
//! once. Where f is undefined somewhere on a box
//! (a division by an interval holding 0, `log` or `sqrt` reaching below 0, `tan` across a pole)
//! the interval evaluations refuse with an error naming the component and the column, rather
//! than guess.

mod kernel;
mod lanes;
mod parse;
mod program;
mod system;
#[cfg(test)]
mod tests;

use std::fmt;

pub use parse::SyntaxError;
pub use program::{Function, JacobianEnclosure, Program};
pub use system::{ExpressionSystem, GrowthFailure};

/// The names an expression may use, besides the constant `pi` and the functions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Names {
    /// The state components, in order.
    pub states: Vec<String>,
    /// The input components, in order.
    pub inputs: Vec<String>,
    /// The parameters and their values.
    pub parameters: Vec<(String, f64)>,
}

/// The functions, which no state, input or parameter may be named after.
pub const FUNCTIONS: [&str; 11] =
    ["sin", "cos", "tan", "atan", "exp", "log", "sqrt", "abs", "tanh", "min", "max"];

impl Names {
    /// Every name with its role, for messages: `x1, x2 (states), u (inputs), m, l (parameters), pi`.
    pub fn listed(&self) -> String {
        let group = |names: Vec<&str>, role: &str| {
            (!names.is_empty()).then(|| format!("{} ({role})", names.join(", ")))
        };
        [
            group(self.states.iter().map(String::as_str).collect(), "states"),
            group(self.inputs.iter().map(String::as_str).collect(), "inputs"),
            group(self.parameters.iter().map(|(n, _)| n.as_str()).collect(), "parameters"),
            Some("pi".to_string()),
        ]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>()
        .join(", ")
    }

    /// Refuses a name given twice (a parameter that shadows a state, say), one that is a
    /// function or `pi`, one that is not an identifier, and a parameter that is not finite.
    pub fn validate(&self) -> Result<(), ExpressionError> {
        let all = self.states.iter().chain(&self.inputs).chain(self.parameters.iter().map(|(n, _)| n));
        let mut seen: Vec<&str> = Vec::new();
        for name in all {
            let identifier = name.chars().next().is_some_and(|c| c.is_alphabetic() || c == '_')
                && name.chars().all(|c| c.is_alphanumeric() || c == '_');
            let why = if !identifier {
                Some("is not a name (letters, digits and _, not starting with a digit)".to_string())
            } else if seen.contains(&name.as_str()) {
                Some(
                    "is given twice: a state, an input and a parameter must have different names".to_string(),
                )
            } else if FUNCTIONS.contains(&name.as_str()) || name == "pi" {
                Some("is a function or the constant pi".to_string())
            } else {
                None
            };
            if let Some(why) = why {
                return Err(ExpressionError {
                    component: None,
                    column: None,
                    message: format!("`{name}` {why}"),
                });
            }
            seen.push(name);
        }
        match self.parameters.iter().find(|(_, v)| !v.is_finite()) {
            Some((name, v)) => Err(ExpressionError {
                component: None,
                column: None,
                message: format!("parameter `{name}` = {v} is not a finite number"),
            }),
            None => Ok(()),
        }
    }
}

/// An expression that cannot be read or evaluated: which component of f (none for an error in
/// the names), at which 1-based column, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpressionError {
    /// The component of f (0-based), if the error is in one.
    pub component: Option<usize>,
    /// The column in that component's text.
    pub column: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ExpressionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(c) = self.component {
            write!(f, "f[{c}]")?;
            if let Some(col) = self.column {
                write!(f, ", column {col}")?;
            }
            write!(f, ": ")?;
        }
        write!(f, "{}", self.message)
    }
}

/// Compiles f, one expression per state component, against the names.
pub fn compile(components: &[String], names: &Names) -> Result<Program, ExpressionError> {
    names.validate()?;
    if components.len() != names.states.len() {
        return Err(ExpressionError {
            component: None,
            column: None,
            message: format!(
                "{} expression{} for {} state{}: f needs one expression per state",
                components.len(),
                if components.len() == 1 { "" } else { "s" },
                names.states.len(),
                if names.states.len() == 1 { "" } else { "s" }
            ),
        });
    }
    let asts = components
        .iter()
        .enumerate()
        .map(|(i, text)| {
            parse::parse(text).map(|ast| (ast, i)).map_err(|e| ExpressionError {
                component: Some(i),
                column: Some(e.column),
                message: e.message,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    program::compile(&asts, names)
}
