//! Atomic file writes: write `<name>.tmpwrite`, then rename, so no reader ever sees half a file.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |f| f.write_all(bytes))
}

/// As [`write()`], with the contents produced by `fill` into a buffered writer on the temporary
/// file (for files too large to build in memory first).
pub fn write_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let tmp = tmp_name(path);
    let res = (|| {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        fill(&mut f)?;
        let f = f.into_inner().map_err(|e| e.into_error())?;
        f.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// As [`write_with`] where every rank of a run calls `fill` (it is collective) and only where
/// `write` is its output written; the others' goes nowhere and they return Ok. `fill` is
/// called exactly once on every rank, even where the file cannot be made.
pub fn write_with_collective(
    path: &Path,
    write: bool,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    if !write {
        return fill(&mut std::io::sink()).map_err(|e| Error::io(path, e));
    }
    let tmp = tmp_name(path);
    let res = match std::fs::File::create(&tmp) {
        Ok(f) => (|| {
            let mut f = std::io::BufWriter::new(f);
            fill(&mut f)?;
            let f = f.into_inner().map_err(|e| e.into_error())?;
            f.sync_data()?;
            std::fs::rename(&tmp, path)
        })(),
        Err(e) => {
            let _ = fill(&mut std::io::sink());
            Err(e)
        }
    };
    res.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

fn tmp_name(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".tmpwrite");
    PathBuf::from(s)
}
