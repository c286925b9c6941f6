//! Output folders whose files are whole or absent.
//!
//! Each file is written under a hidden partial name (`.partial-<name>`),
//! flushed to disk and renamed into place, so that a crash or a full disk
//! never leaves a truncated file under a result's name. When a command
//! fails half-way, the files it had already put in place are removed again:
//! the folder holds all of a run's results or none of them.

use std::fs::File;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The files one command writes into one folder.
pub(crate) struct OutputFolder {
    dir: PathBuf,
    written: Vec<PathBuf>,
}

impl OutputFolder {
    /// Writes `name` by calling `write` with the partial path to write to,
    /// then puts it in place.
    pub(crate) fn write(&mut self, name: &str, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
        let partial = self.dir.join(format!(".partial-{name}"));
        let target = self.dir.join(name);
        let done = write(&partial)
            .and_then(|()| File::open(&partial).and_then(|f| f.sync_all()).map_err(Into::into))
            .and_then(|()| std::fs::rename(&partial, &target).map_err(Into::into));
        if let Err(e) = done {
            let _ = std::fs::remove_file(&partial);
            return Err(e.context(format!("cannot write {}", target.display())));
        }
        self.written.push(target);
        Ok(())
    }

    /// Writes `name` with the given bytes.
    pub(crate) fn write_bytes(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        self.write(name, |path| Ok(std::fs::write(path, bytes)?))
    }
}

/// Runs `body` on the folder `dir` (created if missing); when it fails, the
/// files it wrote are removed and the error says so.
pub(crate) fn with_output_folder<T>(dir: &Path, body: impl FnOnce(&mut OutputFolder) -> Result<T>) -> Result<T> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
    let mut folder = OutputFolder { dir: dir.to_path_buf(), written: Vec::new() };
    body(&mut folder).map_err(|e| {
        let removed = folder.written.iter().filter(|f| std::fs::remove_file(f).is_ok()).count();
        anyhow::anyhow!(
            "{e:#}; removed the {removed} files this command had written to {}, so that no partial results are left",
            dir.display()
        )
    })
}

/// Replaces the text between the markers `<!-- {marker}:begin -->` and
/// `<!-- {marker}:end -->` of `doc` with `section` (appends the markers and
/// the section if the file has none).
pub(crate) fn splice(doc: &Path, marker: &str, section: &str) -> Result<()> {
    let (begin, end) = (format!("<!-- {marker}:begin -->"), format!("<!-- {marker}:end -->"));
    let text = std::fs::read_to_string(doc).unwrap_or_default();
    let block = format!("{begin}\n{section}\n{end}");
    let updated = match (text.find(&begin), text.find(&end)) {
        (Some(b), Some(e)) if b < e => format!("{}{block}{}", &text[..b], &text[e + end.len()..]),
        (None, None) => format!("{}{}{block}\n", text, if text.is_empty() { "" } else { "\n" }),
        _ => anyhow::bail!("{} has one {marker} marker without the other", doc.display()),
    };
    std::fs::write(doc, updated).with_context(|| format!("cannot write {}", doc.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("cesmpc-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        n.sort();
        n
    }

    #[test]
    fn a_failure_half_way_leaves_neither_partial_nor_earlier_files() {
        let dir = temp("fail");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("old.txt"), "an earlier result").unwrap();
        let e = with_output_folder(&dir, |f| {
            f.write_bytes("a.csv", b"whole")?;
            f.write("b.csv", |path| {
                std::fs::write(path, "half of it")?;
                anyhow::bail!("No space left on device")
            })
        })
        .unwrap_err();
        let message = format!("{e:#}");
        assert!(
            message.contains("b.csv") && message.contains("No space left") && message.contains("removed the 1 files")
        );
        assert_eq!(listing(&dir), ["old.txt"]);
        // The same body without the failure leaves both files whole.
        with_output_folder(&dir, |f| {
            f.write_bytes("a.csv", b"whole")?;
            f.write_bytes("b.csv", b"whole too")
        })
        .unwrap();
        assert_eq!(listing(&dir), ["a.csv", "b.csv", "old.txt"]);
        assert_eq!(std::fs::read(dir.join("b.csv")).unwrap(), b"whole too");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_folder_that_cannot_be_created_is_an_error_naming_it() {
        let dir = temp("file");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("plain"), "").unwrap();
        let e = with_output_folder(&dir.join("plain").join("out"), |_| Ok(())).unwrap_err();
        assert!(format!("{e:#}").contains("cannot create output folder"), "{e:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
