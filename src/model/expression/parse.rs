//! The grammar of one component of f, read by precedence climbing (a small hand-written parser:
//! the grammar is a dozen rules, and errors must name the column, which a parser we own says
//! best):
//!
//! ```text
//! sum     = product (("+" | "-") product)*
//! product = unary (("*" | "/") unary)*
//! unary   = "-" unary | power
//! power   = atom ("^" integer)?            integer: an optional "-" and digits, or one in ( )
//! atom    = number | name | name "(" sum ("," sum)* ")" | "(" sum ")"
//! ```
//!
//! so `-x^2` is `-(x^2)` and `2^-1` is refused (write `2^(-1)`). Names are resolved later
//! (`program.rs`), against the system's states, inputs and parameters.

use std::fmt;

/// A syntax error at a 1-based character column.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntaxError {
    /// The column.
    pub column: usize,
    /// What is wrong, and what was expected.
    pub message: String,
}

impl fmt::Display for SyntaxError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "column {}: {}", self.column, self.message)
    }
}

/// A parsed expression; `column` is where each node starts (1-based).
#[derive(Debug, Clone, PartialEq)]
pub enum Ast {
    /// A number.
    Number(f64),
    /// A name, resolved later.
    Name { name: String, column: usize },
    /// `-a`; `column` is the minus sign's.
    Neg { operand: Box<Ast>, column: usize },
    /// `a op b`; `column` is the operator's.
    Binary { op: BinaryOp, left: Box<Ast>, right: Box<Ast>, column: usize },
    /// `a ^ n`; `column` is the caret's.
    Power { base: Box<Ast>, exponent: i32, column: usize },
    /// `name(args)`.
    Call { name: String, column: usize, args: Vec<Ast> },
}

/// The binary operators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    /// `+`.
    Add,
    /// `-`.
    Sub,
    /// `*`.
    Mul,
    /// `/`.
    Div,
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Number(f64),
    Name(String),
    Symbol(char),
    End,
}

/// Tokens with their 1-based columns.
fn tokens(text: &str) -> Result<Vec<(Token, usize)>, SyntaxError> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let column = i + 1;
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || (c == '.' && chars.get(i + 1).is_some_and(char::is_ascii_digit)) {
            let (value, end) = number(&chars, i)?;
            out.push((Token::Number(value), column));
            i = end;
        } else if c.is_alphabetic() || c == '_' {
            let end = (i..chars.len())
                .find(|&j| !(chars[j].is_alphanumeric() || chars[j] == '_'))
                .unwrap_or(chars.len());
            out.push((Token::Name(chars[i..end].iter().collect()), column));
            i = end;
        } else if "+-*/^(),".contains(c) {
            out.push((Token::Symbol(c), column));
            i += 1;
        } else {
            return Err(SyntaxError {
                column,
                message: format!("unexpected character {c:?}; the operators are + - * / ^ and parentheses"),
            });
        }
    }
    out.push((Token::End, chars.len() + 1));
    Ok(out)
}

/// A decimal number with an optional exponent, from `start`; returns it and where it ends.
fn number(chars: &[char], start: usize) -> Result<(f64, usize), SyntaxError> {
    let mut end = start;
    let digits = |end: &mut usize| {
        while *end < chars.len() && chars[*end].is_ascii_digit() {
            *end += 1;
        }
    };
    digits(&mut end);
    if end < chars.len() && chars[end] == '.' {
        end += 1;
        digits(&mut end);
    }
    if end < chars.len() && (chars[end] == 'e' || chars[end] == 'E') {
        let mut e = end + 1;
        if e < chars.len() && (chars[e] == '+' || chars[e] == '-') {
            e += 1;
        }
        if e < chars.len() && chars[e].is_ascii_digit() {
            end = e;
            digits(&mut end);
        }
    }
    let text: String = chars[start..end].iter().collect();
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .map(|v| (v, end))
        .ok_or_else(|| SyntaxError { column: start + 1, message: format!("{text:?} is not a finite number") })
}

struct Parser {
    tokens: Vec<(Token, usize)>,
    at: usize,
}

/// Parses one component of f.
pub fn parse(text: &str) -> Result<Ast, SyntaxError> {
    let mut p = Parser { tokens: tokens(text)?, at: 0 };
    let ast = p.sum()?;
    match p.peek() {
        Token::End => Ok(ast),
        other => Err(p.error(format!("unexpected {} after a complete expression", describe(other)))),
    }
}

fn describe(token: &Token) -> String {
    match token {
        Token::Number(v) => format!("number {v}"),
        Token::Name(n) => format!("name `{n}`"),
        Token::Symbol(c) => format!("`{c}`"),
        Token::End => "end of the expression".to_string(),
    }
}

impl Parser {
    fn peek(&self) -> &Token {
        &self.tokens[self.at].0
    }

    fn column(&self) -> usize {
        self.tokens[self.at].1
    }

    fn next(&mut self) -> (Token, usize) {
        let t = self.tokens[self.at].clone();
        if t.0 != Token::End {
            self.at += 1;
        }
        t
    }

    fn error(&self, message: String) -> SyntaxError {
        SyntaxError { column: self.column(), message }
    }

    fn eat(&mut self, symbol: char) -> bool {
        if *self.peek() == Token::Symbol(symbol) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    fn expect(&mut self, symbol: char, context: &str) -> Result<(), SyntaxError> {
        if self.eat(symbol) {
            Ok(())
        } else {
            Err(self.error(format!("expected `{symbol}` {context}, found {}", describe(self.peek()))))
        }
    }

    fn sum(&mut self) -> Result<Ast, SyntaxError> {
        self.left_associative(&[('+', BinaryOp::Add), ('-', BinaryOp::Sub)], Parser::product)
    }

    fn product(&mut self) -> Result<Ast, SyntaxError> {
        self.left_associative(&[('*', BinaryOp::Mul), ('/', BinaryOp::Div)], Parser::unary)
    }

    /// `operand (op operand)*` for the operators of one precedence level, folded to the left.
    fn left_associative(
        &mut self,
        operators: &[(char, BinaryOp)],
        operand: fn(&mut Parser) -> Result<Ast, SyntaxError>,
    ) -> Result<Ast, SyntaxError> {
        let mut left = operand(self)?;
        loop {
            let Some(&(_, op)) = operators.iter().find(|(c, _)| *self.peek() == Token::Symbol(*c)) else {
                return Ok(left);
            };
            let column = self.column();
            self.at += 1;
            let right = operand(self)?;
            left = Ast::Binary { op, left: Box::new(left), right: Box::new(right), column };
        }
    }

    fn unary(&mut self) -> Result<Ast, SyntaxError> {
        let column = self.column();
        if self.eat('-') {
            return Ok(Ast::Neg { operand: Box::new(self.unary()?), column });
        }
        self.power()
    }

    fn power(&mut self) -> Result<Ast, SyntaxError> {
        let base = self.atom()?;
        let column = self.column();
        if !self.eat('^') {
            return Ok(base);
        }
        let exponent = self.integer()?;
        if *self.peek() == Token::Symbol('^') {
            return Err(self.error("`a ^ n ^ m` is ambiguous: write (a ^ n) ^ m or a ^ (n m)".into()));
        }
        Ok(Ast::Power { base: Box::new(base), exponent, column })
    }

    /// The exponent: digits, or `(`, an optional `-`, digits, `)`.
    fn integer(&mut self) -> Result<i32, SyntaxError> {
        let parenthesised = self.eat('(');
        let negative = parenthesised && self.eat('-');
        let column = self.column();
        let value = match self.next().0 {
            Token::Number(v) if v.fract() == 0.0 && v.abs() <= 64.0 => v as i32,
            other => {
                return Err(SyntaxError {
                    column,
                    message: format!(
                        "the exponent of ^ must be an integer from -64 to 64 (a negative one in parentheses: x^(-2)), found {}",
                        describe(&other)
                    ),
                });
            }
        };
        if parenthesised {
            self.expect(')', "after the exponent")?;
        }
        Ok(if negative { -value } else { value })
    }

    fn atom(&mut self) -> Result<Ast, SyntaxError> {
        let (token, column) = self.next();
        match token {
            Token::Number(v) => Ok(Ast::Number(v)),
            Token::Symbol('(') => {
                let inner = self.sum()?;
                self.expect(')', "to close the parenthesis")?;
                Ok(inner)
            }
            Token::Name(name) if self.eat('(') => {
                let mut args = vec![self.sum()?];
                while self.eat(',') {
                    args.push(self.sum()?);
                }
                self.expect(')', &format!("to close the arguments of {name}"))?;
                Ok(Ast::Call { name, column, args })
            }
            Token::Name(name) => Ok(Ast::Name { name, column }),
            other => Err(SyntaxError {
                column,
                message: format!("expected a number, a name or `(`, found {}", describe(&other)),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn name(n: &str, column: usize) -> Box<Ast> {
        Box::new(Ast::Name { name: n.into(), column })
    }

    #[test]
    fn precedence_and_associativity_are_the_usual_ones() {
        // -x^2 is -(x^2); a - b - c is (a - b) - c; * binds tighter than +.
        assert_eq!(
            parse("-x^2").expect("valid"),
            Ast::Neg {
                operand: Box::new(Ast::Power { base: name("x", 2), exponent: 2, column: 3 }),
                column: 1
            }
        );
        let Ast::Binary { op: BinaryOp::Sub, left, .. } = parse("a - b - c").expect("valid") else {
            panic!()
        };
        assert!(matches!(*left, Ast::Binary { op: BinaryOp::Sub, .. }));
        let Ast::Binary { op: BinaryOp::Add, right, .. } = parse("a + b * c").expect("valid") else {
            panic!()
        };
        assert!(matches!(*right, Ast::Binary { op: BinaryOp::Mul, .. }));
        assert_eq!(
            parse("x^(-2)").expect("valid"),
            Ast::Power { base: name("x", 1), exponent: -2, column: 2 }
        );
        assert_eq!(parse("1.5e-3").expect("valid"), Ast::Number(1.5e-3));
        let Ast::Call { name, args, column } = parse(" max(x, 2)").expect("valid") else { panic!() };
        assert_eq!((name.as_str(), args.len(), column), ("max", 2, 2));
    }

    #[test]
    fn syntax_errors_name_the_column() {
        for (text, column, says) in [
            ("x2 + ", 6, "expected a number"),
            ("(x1 + 2", 8, "expected `)`"),
            ("x1 $ 2", 4, "unexpected character"),
            ("x ^ 1.5", 5, "integer"),
            ("x ^ -1", 5, "integer"),
            ("x ^ 2 ^ 3", 7, "ambiguous"),
            ("sin(x", 6, "close the arguments of sin"),
            ("x y", 3, "after a complete expression"),
        ] {
            let e = parse(text).expect_err(text);
            assert_eq!(e.column, column, "{text}: {e}");
            assert!(e.message.contains(says), "{text}: {e}");
        }
    }
}
