//! Spans of JSON text: a top-level member's value and an array's elements, as the text holds
//! them, so that `--merge` copies rows without parsing and printing their numbers again. The
//! text must already be valid JSON (the caller parsed it); on anything else the answer is `None`.

/// The first byte after the whitespace at `i`.
fn skip_whitespace(text: &[u8], mut i: usize) -> usize {
    while i < text.len() && text[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// The end (exclusive) of the string whose opening quote is at `i`.
fn string_end(text: &[u8], mut i: usize) -> Option<usize> {
    i += 1;
    while i < text.len() {
        match text[i] {
            b'\\' => i += 2,
            b'"' => return Some(i + 1),
            _ => i += 1,
        }
    }
    None
}

/// The end (exclusive) of the value that starts at `i`.
fn value_end(text: &[u8], i: usize) -> Option<usize> {
    match *text.get(i)? {
        b'"' => string_end(text, i),
        b'{' | b'[' => {
            let mut depth = 0usize;
            let mut j = i;
            while j < text.len() {
                match text[j] {
                    b'"' => {
                        j = string_end(text, j)?;
                        continue;
                    }
                    b'{' | b'[' => depth += 1,
                    b'}' | b']' => {
                        depth -= 1;
                        if depth == 0 {
                            return Some(j + 1);
                        }
                    }
                    _ => {}
                }
                j += 1;
            }
            None
        }
        _ => Some(
            i + text[i..]
                .iter()
                .position(|b| matches!(b, b',' | b'}' | b']') || b.is_ascii_whitespace())
                .unwrap_or(text.len() - i),
        ),
    }
}

/// The text of the value of the top-level member `key` of the object `text`.
pub fn member<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    let bytes = text.as_bytes();
    let mut i = skip_whitespace(bytes, 0);
    if bytes.get(i) != Some(&b'{') {
        return None;
    }
    i += 1;
    loop {
        i = skip_whitespace(bytes, i);
        if bytes.get(i) != Some(&b'"') {
            return None;
        }
        let key_end = string_end(bytes, i)?;
        let name = &text[i + 1..key_end - 1];
        i = skip_whitespace(bytes, key_end);
        if bytes.get(i) != Some(&b':') {
            return None;
        }
        let start = skip_whitespace(bytes, i + 1);
        let end = value_end(bytes, start)?;
        if name == key {
            return Some(&text[start..end]);
        }
        i = skip_whitespace(bytes, end);
        if bytes.get(i) != Some(&b',') {
            return None;
        }
        i += 1;
    }
}

/// The texts of the elements of the array `text`.
pub fn array_elements(text: &str) -> Option<Vec<&str>> {
    let bytes = text.as_bytes();
    if bytes.first() != Some(&b'[') {
        return None;
    }
    let mut elements = Vec::new();
    let mut i = skip_whitespace(bytes, 1);
    if bytes.get(i) == Some(&b']') {
        return Some(elements);
    }
    loop {
        let end = value_end(bytes, i)?;
        elements.push(&text[i..end]);
        i = skip_whitespace(bytes, end);
        match bytes.get(i) {
            Some(b',') => i = skip_whitespace(bytes, i + 1),
            Some(b']') => return Some(elements),
            _ => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_and_elements_are_found_as_written() {
        let text =
            r#"{ "a" : "x,}\"]", "rows": [ {"v": 0.9698103369533733, "s": "[{"}, 2 ,[3]], "z": null }"#;
        assert_eq!(member(text, "a"), Some(r#""x,}\"]""#));
        assert_eq!(member(text, "z"), Some("null"));
        assert_eq!(member(text, "missing"), None);
        let rows = member(text, "rows").and_then(array_elements).expect("an array");
        assert_eq!(rows, [r#"{"v": 0.9698103369533733, "s": "[{"}"#, "2", "[3]"]);
        assert_eq!(array_elements("[]"), Some(Vec::new()));
        assert_eq!(member("[1]", "a"), None);
    }
}
