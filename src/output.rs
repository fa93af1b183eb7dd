//! Output files written whole or not at all: a temporary name beside the target, renamed when
//! complete, so that an interrupted run never leaves a truncated file under the final name.
//! Exports are also sealed: their last member is a checksum of every byte before it, so that a
//! truncated or edited export is refused when it is read back ([`verify_sealed`]).

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The temporary name beside `path` that a write goes to before it is renamed into place.
pub fn temporary_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".tmp{}", std::process::id()));
    path.with_file_name(name)
}

/// Fails early, before any computation, if `path` cannot be created: probes by creating and
/// removing the temporary file the write will use. Leaves nothing behind.
pub fn check_writable(path: &Path) -> Result<()> {
    let not_a_file = |what: &str| Error::Write {
        file: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{what}; give a file name")),
    };
    if path.is_dir() {
        return Err(not_a_file("is a folder"));
    }
    if path.file_name().is_none() || path.as_os_str().to_string_lossy().ends_with('/') {
        return Err(not_a_file("names no file"));
    }
    let tmp = temporary_path(path);
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|source| Error::Write { file: path.to_path_buf(), source })?;
    std::fs::remove_file(&tmp).map_err(|source| Error::Write { file: path.to_path_buf(), source })
}

/// Writes `path` through `write` into a temporary file, then renames it into place. On any error
/// the temporary file is removed and `path` is untouched.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = temporary_path(path);
    let result = (|| -> std::io::Result<()> {
        let file = File::create(&tmp)?;
        let mut out = BufWriter::new(file);
        write(&mut out)?;
        out.flush()?;
        out.get_ref().sync_all()?;
        drop(out);
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write { file: path.to_path_buf(), source }
    })
}

/// The checksum's name in a sealed export: 64-bit FNV-1a, which detects truncation and accidental
/// edits (it is not a cryptographic signature).
pub const CHECKSUM_ALGORITHM: &str = "fnv1a64";

/// 64-bit FNV-1a, continued from `hash` over `bytes`.
pub(crate) fn fnv1a64(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3))
}

/// The 64-bit FNV-1a offset basis: the hash of no bytes.
pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// What comes before the checksum's hex digits, and after them.
fn seal_start() -> String {
    format!(",\n  \"checksum\": \"{CHECKSUM_ALGORITHM}:")
}
const SEAL_END: &str = "\"\n}";

/// A writer that passes a JSON document through while hashing it, holding back its closing `}`
/// (and what follows it) so that [`Sealer::finish`] can append the checksum member before it.
struct Sealer<'a> {
    out: &'a mut dyn Write,
    hash: u64,
    tail: Vec<u8>,
}

impl Sealer<'_> {
    /// Bytes kept back: enough for the closing `}` and its newline.
    const TAIL: usize = 64;

    /// Replaces the document's closing brace (and the white space around it) by the checksum
    /// member, its own line, and the brace: `,\n  "checksum": "fnv1a64:<16 hex digits>"\n}\n`.
    /// The checksum covers every byte before its member.
    fn finish(mut self) -> std::io::Result<()> {
        let trim = |tail: &mut Vec<u8>| {
            while tail.last().is_some_and(u8::is_ascii_whitespace) {
                tail.pop();
            }
        };
        trim(&mut self.tail);
        let closed = self.tail.pop() == Some(b'}');
        trim(&mut self.tail);
        if !closed || self.tail.last() == Some(&b'{') {
            let message = "an export must be one JSON object with at least one member";
            return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, message));
        }
        self.hash = fnv1a64(self.hash, &self.tail);
        self.out.write_all(&self.tail)?;
        writeln!(self.out, "{}{:016x}{SEAL_END}", seal_start(), self.hash)
    }
}

impl Write for Sealer<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.tail.extend_from_slice(buf);
        if self.tail.len() > 2 * Self::TAIL {
            let cut = self.tail.len() - Self::TAIL;
            self.hash = fnv1a64(self.hash, &self.tail[..cut]);
            self.out.write_all(&self.tail[..cut])?;
            self.tail.drain(..cut);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Writes the JSON object `write` produces to `out`, sealed: the checksum member is appended as
/// its last member (every exporter calls this, so each export is sealed wherever it is written).
pub fn seal(
    out: &mut dyn Write,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut sealer = Sealer { out, hash: FNV_OFFSET, tail: Vec::with_capacity(3 * Sealer::TAIL) };
    write(&mut sealer)?;
    sealer.finish()
}

/// Checks the seal of an export's text: it must end with the checksum member that [`seal`]
/// appends, and the checksum must match every byte before it. Returns the
/// problem in words (truncated, edited, no checksum) for the caller to attach to the file name.
pub fn verify_sealed(text: &str) -> std::result::Result<(), String> {
    let body = text.trim_end();
    let marker = seal_start();
    let Some(at) = body.rfind(&marker) else {
        return Err(if body.ends_with('}') {
            "has no checksum: it was written by another program or an older symbench, or edited".into()
        } else {
            "is truncated: it does not end with its checksum".into()
        });
    };
    let digits = &body[at + marker.len()..];
    let Some(stated) = digits.strip_suffix(SEAL_END).filter(|d| d.len() == 16) else {
        return Err("is truncated or edited after its checksum".into());
    };
    let stated =
        u64::from_str_radix(stated, 16).map_err(|_| format!("has a malformed checksum {stated:?}"))?;
    let actual = fnv1a64(FNV_OFFSET, &body.as_bytes()[..at]);
    if actual != stated {
        return Err(format!(
            "does not match its checksum ({CHECKSUM_ALGORITHM} {stated:016x} stated, {actual:016x} computed): it was edited or damaged after it was written"
        ));
    }
    Ok(())
}

/// The exports symbench writes, each with the format version this build writes and reads.
pub const EXPORT_FORMATS: [(&str, u64); 3] =
    [("symbench-abstraction", 2), ("symbench-delay-abstraction", 2), ("symbench-controller", 2)];

/// The version of `format` this build writes (see [`EXPORT_FORMATS`]).
pub fn export_version(format: &str) -> u64 {
    EXPORT_FORMATS.iter().find(|(f, _)| *f == format).map_or(0, |(_, v)| *v)
}

/// What [`verify_export`] found in a valid export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportHeader {
    /// One of [`EXPORT_FORMATS`].
    pub format: String,
    /// Its version.
    pub version: u64,
}

/// Verifies the text of an export before anything in it is used: a known format, the version
/// this build reads, an intact seal ([`verify_sealed`]) and valid JSON. A file of another version
/// is named as such even when it has no seal (version 1 had none). The error is in words, for the
/// caller to attach to the file name.
pub fn verify_export(text: &str) -> std::result::Result<ExportHeader, String> {
    let (format, version) = peek_header(text);
    if let Some(format) = &format {
        check_header(format, version)?;
    }
    verify_sealed(text)?;
    #[derive(serde::Deserialize)]
    struct Header {
        format: String,
        version: u64,
    }
    let header: Header = serde_json::from_str(text).map_err(|e| format!("is not a symbench export ({e})"))?;
    check_header(&header.format, Some(header.version))?;
    Ok(ExportHeader { format: header.format, version: header.version })
}

/// A known format and, if given, the version this build reads.
fn check_header(format: &str, version: Option<u64>) -> std::result::Result<(), String> {
    let expected = export_version(format);
    if expected == 0 {
        return Err(format!("is a {format:?} file, not one of symbench's exports"));
    }
    match version {
        Some(v) if v != expected => {
            Err(format!("is {format} version {v}; this symbench reads version {expected}: export it again"))
        }
        _ => Ok(()),
    }
}

/// Reads and verifies an export file ([`verify_export`]); the error names the file.
pub fn verify_export_file(path: &Path) -> Result<(ExportHeader, u64)> {
    let named = |message: String| Error::invalid(path.display().to_string(), message);
    let bytes = std::fs::read(path).map_err(|e| named(format!("cannot read the export: {e}")))?;
    let text =
        std::str::from_utf8(&bytes).map_err(|_| named("is not a symbench export (not UTF-8 text)".into()))?;
    let header = verify_export(text).map_err(named)?;
    Ok((header, bytes.len() as u64))
}

/// The `"format"` and `"version"` of an export from its first lines (every export puts them
/// first), without parsing the rest; `None` for what is not there.
fn peek_header(text: &str) -> (Option<String>, Option<u64>) {
    let head = &text[..text.floor_char_boundary(4096)];
    let value_after = |key: &str| {
        let at = head.find(key)? + key.len();
        Some(head[at..].trim_start().strip_prefix(':')?.trim_start())
    };
    let format =
        value_after("\"format\"").and_then(|v| v.strip_prefix('"')?.split('"').next()).map(str::to_string);
    let version = value_after("\"version\"").and_then(|digits| {
        let end = digits.find(|c: char| !c.is_ascii_digit()).unwrap_or(digits.len());
        digits[..end].parse().ok()
    });
    (format, version)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sealed(doc: &str) -> String {
        let mut out = Vec::new();
        seal(&mut out, |w| w.write_all(doc.as_bytes())).expect("seal");
        String::from_utf8(out).expect("utf-8")
    }

    #[test]
    fn a_sealed_export_is_json_with_its_checksum_last_and_verifies() {
        let long = format!("{{\n  \"format\": \"x\",\n  \"rows\": [{}]\n}}\n", "1,".repeat(500) + "1");
        for doc in ["{\"a\":1}", "{\"a\":1}\n", long.as_str()] {
            let text = sealed(doc);
            let value: serde_json::Value = serde_json::from_str(&text).expect("json");
            let checksum = value["checksum"].as_str().expect("checksum");
            assert!(checksum.starts_with("fnv1a64:") && checksum.len() == 8 + 16, "{checksum}");
            assert_eq!(verify_sealed(&text), Ok(()), "{text}");
            assert!(text.ends_with("\"\n}\n"), "{text}");
        }
        // The FNV-1a 64 reference values: the offset basis, and "a".
        assert_eq!(fnv1a64(FNV_OFFSET, b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(FNV_OFFSET, b"a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn truncated_edited_and_unsealed_texts_are_refused_with_the_reason() {
        let text = sealed("{\"rows\": [1, 2, 3], \"name\": \"arm\"}");
        let edited = text.replace("2", "7");
        assert!(verify_sealed(&edited).expect_err("edited").contains("does not match its checksum"));
        for cut in [1, 5, text.len() / 2, text.len() - 3] {
            let message = verify_sealed(&text[..cut]).expect_err("truncated");
            assert!(message.contains("truncated") || message.contains("no checksum"), "{cut}: {message}");
        }
        let message = verify_sealed("{\"rows\": [1]}").expect_err("unsealed");
        assert!(message.contains("has no checksum"), "{message}");
        let message = verify_sealed(&text.replace("fnv1a64:", "fnv1a64:zz")).expect_err("malformed");
        assert!(message.contains("truncated or edited") || message.contains("malformed"), "{message}");
    }

    #[test]
    fn exports_of_another_version_or_format_are_named_as_such() {
        let v1 = "{\n  \"format\": \"symbench-abstraction\",\n  \"version\": 1,\n  \"cells\": []\n}\n";
        let message = verify_export(v1).expect_err("v1");
        assert!(
            message.contains("symbench-abstraction version 1; this symbench reads version 2"),
            "{message}"
        );
        let other = sealed("{\"format\": \"geojson\", \"version\": 2}");
        assert!(verify_export(&other).expect_err("other").contains("not one of symbench's exports"));
        let good = sealed("{\"format\": \"symbench-controller\", \"version\": 2, \"modes\": []}");
        let header = verify_export(&good).expect("valid");
        assert_eq!((header.format.as_str(), header.version), ("symbench-controller", 2));
        assert!(verify_export(&good[..good.len() / 2]).expect_err("cut").contains("truncated"));
        assert!(verify_export("").is_err() && verify_export("\u{e9}\u{e9}").is_err());
    }

    #[test]
    fn a_document_that_is_not_an_object_cannot_be_sealed() {
        let mut out = Vec::new();
        assert!(seal(&mut out, |w| w.write_all(b"[1, 2]")).is_err());
        assert!(seal(&mut out, |w| w.write_all(b"{ }")).is_err());
    }
}
