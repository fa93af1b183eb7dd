//! Where in a world file the TOML parser's error lies, as a dotted key (`state.quantizer.eta`,
//! `state.refine[0].lambda_delta`), so that a mistyped, misspelled, missing or duplicated key is
//! named like the keys the validators name. The parser reports a byte span; the document is
//! parsed again with spans (best effort, so that a file with a syntax error still has a tree) and
//! the span is matched against its keys and values.

use std::ops::Range;
use std::path::Path;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::error::Error;

/// One key of the document: its dotted name, the span of the key and of its value, and whether
/// the value is a table written as a `[header]` (whose span is the header only).
struct Entry {
    path: String,
    key_span: Range<usize>,
    value_span: Range<usize>,
    is_table: bool,
}

/// The world's [`Error::ParseWorld`] for the parser's error `e` on `text`, with the key it is
/// about when there is one.
pub(super) fn parse_error(file: &Path, text: &str, e: &toml::de::Error) -> Error {
    Error::ParseWorld {
        file: file.to_path_buf(),
        key: key_of(text, e.span(), e.message()),
        message: e.to_string().trim_end().to_string(),
    }
}

/// The dotted key the error at `span` with `message` is about, if any.
fn key_of(text: &str, span: Option<Range<usize>>, message: &str) -> Option<String> {
    let (root, syntax_errors) = DeTable::parse_recoverable(text);
    let mut entries = Vec::new();
    collect(root.get_ref(), "", &mut entries);
    let missing = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split_once('`'))
        .map(|(name, _)| name.to_string());
    let Some(span) = span.filter(|s| s.end <= text.len()) else { return missing };
    if let Some(name) = missing {
        // The span is the table lacking the field: its header, or the inline table.
        let table = entries.iter().filter(|e| e.is_table && contains(&e.value_span, &span)).min_by_key(width);
        return Some(match table {
            Some(t) => format!("{}.{name}", t.path),
            None => name,
        });
    }
    if let Some(e) = entries.iter().find(|e| e.key_span == span) {
        return Some(e.path.clone());
    }
    let innermost = entries
        .iter()
        .filter(|e| contains(&e.value_span, &span) || contains(&e.key_span, &span))
        .min_by_key(width);
    if message != "duplicate key" {
        // After a syntax error the tree is a guess: name no key rather than a wrong one.
        return innermost.filter(|_| syntax_errors.is_empty()).map(|e| e.path.clone());
    }
    // A duplicate is not in the tree: name it inside the inline table around it, or else under the
    // last `[header]` before it.
    let name = text.get(span.clone())?.trim().trim_matches(|c| c == '"' || c == '\'');
    let table = innermost.filter(|e| e.is_table).or_else(|| {
        entries
            .iter()
            .filter(|e| e.is_table && is_header(text, e) && e.value_span.end <= span.start)
            .max_by_key(|e| e.value_span.end)
    });
    Some(match table {
        Some(t) => format!("{}.{name}", t.path),
        None => name.to_string(),
    })
}

fn width(e: &&Entry) -> usize {
    e.value_span.end.saturating_sub(e.value_span.start)
}

fn contains(outer: &Range<usize>, inner: &Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end && outer.start < outer.end
}

/// Whether the table is written as a `[header]` (or `[[header]]`) rather than inline.
fn is_header(text: &str, e: &Entry) -> bool {
    text.get(e.value_span.clone()).is_some_and(|s| s.starts_with('['))
}

/// Every key under `table`, named below `prefix`; tables inside arrays are named `key[i]`.
fn collect(table: &DeTable<'_>, prefix: &str, out: &mut Vec<Entry>) {
    for (key, value) in table.iter() {
        let path =
            if prefix.is_empty() { key.get_ref().to_string() } else { format!("{prefix}.{}", key.get_ref()) };
        push(&path, Some(key.span()), value, out);
    }
}

fn push(path: &str, key_span: Option<Range<usize>>, value: &Spanned<DeValue<'_>>, out: &mut Vec<Entry>) {
    let is_table = matches!(value.get_ref(), DeValue::Table(_));
    out.push(Entry {
        path: path.to_string(),
        key_span: key_span.unwrap_or(0..0),
        value_span: value.span(),
        is_table,
    });
    match value.get_ref() {
        DeValue::Table(t) => collect(t, path, out),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                if matches!(item.get_ref(), DeValue::Table(_)) {
                    push(&format!("{path}[{i}]"), None, item, out);
                }
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        a: A,
        #[serde(default)]
        r: Vec<A>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct A {
        x: f64,
        q: Option<B>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct B {
        eta: f64,
    }

    fn key(text: &str) -> Option<String> {
        let e = toml::from_str::<Doc>(text).expect_err("invalid");
        key_of(text, e.span(), e.message())
    }

    #[test]
    fn parser_errors_are_named_by_their_dotted_key() {
        assert_eq!(key("[a]\nx = true\n").as_deref(), Some("a.x"));
        assert_eq!(key("[a]\nx = 1.0\nq = { eta = \"s\" }\n").as_deref(), Some("a.q.eta"));
        assert_eq!(key("[a]\nx = 1.0\ny = 2\n").as_deref(), Some("a.y"));
        assert_eq!(key("[a]\nq = { eta = 1.0 }\n").as_deref(), Some("a.x"));
        assert_eq!(key("[a]\nx = 1.0\nq = {}\n").as_deref(), Some("a.q.eta"));
        assert_eq!(key("[b]\n").as_deref(), Some("b"));
        assert_eq!(key("x = 1\n").as_deref(), Some("x"));
        assert_eq!(key("[a]\nx = 1.0\n[[r]]\nx = 1.0\n[[r]]\nx = []\n").as_deref(), Some("r[1].x"));
        assert_eq!(key("[a]\nx = 1.0\nx = 2.0\n").as_deref(), Some("a.x"));
        assert_eq!(key("[a]\nx = 1.0\nq = { eta = 1.0, eta = 2.0 }\n").as_deref(), Some("a.q.eta"));
        assert_eq!(key("[a]\nx = 1.0\n[a]\n").as_deref(), Some("a"));
        assert_eq!(key("[a]\nx = 1.0\n[[r]]\nx = 1.0\nx = 2.0\n").as_deref(), Some("r[0].x"));
        assert_eq!(key("[a]\nx = 1.0\n[[r]]\n").as_deref(), Some("r[0].x"));
        assert_eq!(key("[a]\nx = [1.0\n").as_deref(), None);
        assert_eq!(key("[a]\nx = 1.0\n[b\ny = 2\n").as_deref(), None);
        assert_eq!(key("%%%\n").as_deref(), None);
    }
}
