//! Output files written whole or not at all: a temporary name beside the target, renamed when
//! complete, so that an interrupted run never leaves a truncated file under the final name.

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
