//! Overrides of world keys (`compare --set state.quantizer.eta=0.03`): the dotted key is set in
//! the file's TOML before it is validated, so that a bad key or value gets exactly the error a
//! world file with that key would get.

use toml::{Table, Value};

use crate::error::{Error, Result};

/// One `key=value` override; the value is TOML (a number, a string, an array, an inline table)
/// or, when it does not parse as TOML, a bare string (`per-cell` for `"per-cell"`).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The dotted key, with `[i]` for array elements: `state.axes[0].eta`.
    pub key: String,
    /// The value as given.
    pub value: String,
}

/// Splits `key=v1,v2,...` into the key and its values; commas inside brackets, braces or quotes
/// belong to a value (`abstraction.disturbance=[1e-3,2e-3],[0,0]` has two values).
pub fn parse_sweep(spec: &str) -> Result<(String, Vec<String>)> {
    let (key, values) = spec
        .split_once('=')
        .ok_or_else(|| Error::invalid("--set", format!("expects key=value[,value...], got {spec:?}")))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(Error::invalid("--set", format!("the key is empty in {spec:?}")));
    }
    let mut out = Vec::new();
    let (mut depth, mut quoted, mut current) = (0i32, false, String::new());
    for ch in values.chars() {
        match ch {
            '"' => quoted = !quoted,
            '[' | '{' if !quoted => depth += 1,
            ']' | '}' if !quoted => depth -= 1,
            ',' if depth == 0 && !quoted => {
                out.push(std::mem::take(&mut current).trim().to_string());
                continue;
            }
            _ => {}
        }
        current.push(ch);
    }
    out.push(current.trim().to_string());
    if out.iter().any(String::is_empty) {
        return Err(Error::invalid("--set", format!("{spec:?} has an empty value")));
    }
    Ok((key.to_string(), out))
}

fn value_of(raw: &str) -> Value {
    match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut table) => table.remove("v").unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}

/// One segment of a dotted key: a name, with an index when it reads `name[i]`.
fn segment(part: &str) -> Result<(&str, Option<usize>)> {
    let Some((name, rest)) = part.split_once('[') else { return Ok((part, None)) };
    let index = rest
        .strip_suffix(']')
        .and_then(|i| i.parse::<usize>().ok())
        .ok_or_else(|| Error::invalid("--set", format!("bad index in {part:?}")))?;
    Ok((name, Some(index)))
}

/// The table at `path` under `table`, creating missing tables; `None` if a value there is not a
/// table.
fn table_at<'t>(table: &'t mut Table, key: &str, path: &[&str]) -> Result<&'t mut Table> {
    let not_a_table = || Error::invalid("--set", format!("{key}: a part of the key is not a table"));
    let mut here = table;
    for part in path {
        let (name, index) = segment(part)?;
        let entry = here.entry(name.to_string()).or_insert_with(|| Value::Table(Table::new()));
        let value = match index {
            None => entry,
            Some(i) => entry
                .as_array_mut()
                .and_then(|a| a.get_mut(i))
                .ok_or_else(|| Error::invalid("--set", format!("{key}: {part} has no element {i}")))?,
        };
        here = value.as_table_mut().ok_or_else(not_a_table)?;
    }
    Ok(here)
}

/// The world text with every override applied, as TOML text for [`World::parse`].
///
/// [`World::parse`]: crate::world::World::parse
pub fn apply(text: &str, file: &std::path::Path, overrides: &[Override]) -> Result<String> {
    let mut doc: Table = toml::from_str(text).map_err(|e| super::locate::parse_error(file, text, &e))?;
    for o in overrides {
        let parts: Vec<&str> = o.key.split('.').collect();
        let (last, path) = parts.split_last().ok_or_else(|| Error::invalid("--set", "an empty key"))?;
        let (name, index) = segment(last)?;
        let table = table_at(&mut doc, &o.key, path)?;
        let value = value_of(&o.value);
        match index {
            None => {
                table.insert(name.to_string(), value);
            }
            Some(i) => {
                let slot = table.get_mut(name).and_then(Value::as_array_mut).and_then(|a| a.get_mut(i));
                *slot.ok_or_else(|| Error::invalid("--set", format!("{}: no element {i}", o.key)))? = value;
            }
        }
    }
    toml::to_string(&doc).map_err(|e| Error::invalid("--set", format!("cannot write the world back: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_split_on_top_level_commas() {
        assert_eq!(parse_sweep("a.b=1,2").expect("ok"), ("a.b".into(), vec!["1".into(), "2".into()]));
        let (_, v) = parse_sweep("d=[1e-3,2e-3],[0,0]").expect("ok");
        assert_eq!(v, vec!["[1e-3,2e-3]".to_string(), "[0,0]".to_string()]);
        let (_, v) = parse_sweep("q={ kind = \"uniform\", eta = 0.1 }").expect("ok");
        assert_eq!(v.len(), 1);
        assert!(parse_sweep("novalue").is_err());
        assert!(parse_sweep("a=1,,2").is_err());
    }

    #[test]
    fn overrides_set_nested_keys_and_bare_strings() {
        let text = "[state]\nquantizer = { kind = \"uniform\", eta = 0.2 }\naxes = [{ eta = 1 }]\n";
        let set = |key: &str, value: &str| Override { key: key.into(), value: value.into() };
        let out = apply(
            text,
            std::path::Path::new("w.toml"),
            &[
                set("state.quantizer.eta", "0.05"),
                set("abstraction.delay_segments", "per-cell"),
                set("state.axes[0].eta", "2"),
            ],
        )
        .expect("applies");
        let doc: Table = toml::from_str(&out).expect("toml");
        assert_eq!(doc["state"]["quantizer"]["eta"].as_float(), Some(0.05));
        assert_eq!(doc["abstraction"]["delay_segments"].as_str(), Some("per-cell"));
        assert_eq!(doc["state"]["axes"][0]["eta"].as_integer(), Some(2));
        assert!(apply(text, std::path::Path::new("w.toml"), &[set("state.quantizer.eta.x", "1")]).is_err());
        assert!(apply(text, std::path::Path::new("w.toml"), &[set("state.axes[3].eta", "1")]).is_err());
    }
}
