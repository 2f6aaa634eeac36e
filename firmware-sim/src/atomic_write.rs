//! Whole-or-nothing replacement of a file or a folder: the new content is written under a
//! unique temporary name in the destination's own folder (so no two writers, threads or
//! processes, ever share one) and then renamed over the destination. Readers see the old
//! content or the new one, never a half-written one. Used for the flash file, the
//! trainer's checkpoints and the sweep's job state.
//!
//! The temporary entries are created with the permissions a plain `fs::write` /
//! `fs::create_dir` would give (0o666 / 0o777 less the umask), not tempfile's private
//! default, so a replaced file keeps the usual permissions.

use std::fs;
use std::io::{self, Write as _};
use std::path::Path;

/// The folder `path` lives in (`.` for a bare file name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The prefix of `path`'s temporary entries: `.NAME.` (tempfile adds random letters).
fn temp_prefix(path: &Path) -> String {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    format!(".{name}.")
}

/// Gives `builder`'s entries ordinary permissions: `mode` less the umask (unix).
fn ordinary_permissions(builder: &mut tempfile::Builder<'_, '_>, mode: u32) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        builder.permissions(fs::Permissions::from_mode(mode));
    }
    #[cfg(not(unix))]
    let _ = (builder, mode);
}

/// Writes `bytes` to `path` atomically: a unique temporary file in the same folder,
/// synced, then renamed over `path`.
pub fn write_file(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let prefix = temp_prefix(path);
    let mut builder = tempfile::Builder::new();
    ordinary_permissions(builder.prefix(&prefix), 0o666);
    let mut tmp = builder.tempfile_in(parent_of(path))?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

/// Replaces the folder `path` with one that `fill` writes: `fill` gets a unique
/// temporary folder beside `path`; when it succeeds, the old `path` (if any) is removed
/// and the new folder renamed into its place. When `fill` fails, the temporary folder is
/// removed and `path` is left as it was.
pub fn replace_dir(
    path: &Path,
    fill: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let prefix = temp_prefix(path);
    let mut builder = tempfile::Builder::new();
    ordinary_permissions(builder.prefix(&prefix), 0o777);
    let tmp = builder.tempdir_in(parent_of(path))?;
    fill(tmp.path())?;
    if path.exists() {
        fs::remove_dir_all(path)?;
    }
    fs::rename(tmp.path(), path)?;
    // Renamed away: nothing is left for the guard to clean up.
    let _ = tmp.keep();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("tessera-atomic-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_file_is_replaced_whole_and_no_temporary_is_left() {
        let dir = scratch("file");
        let path = dir.join("state.json");
        write_file(&path, b"old").unwrap();
        write_file(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(entries(&dir), ["state.json"]);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = fs::metadata(&path).unwrap().permissions().mode();
            assert_ne!(mode & 0o600, 0, "owner can read and write");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn concurrent_writers_never_share_a_temporary() {
        let dir = scratch("threads");
        let path = dir.join("row.txt");
        std::thread::scope(|s| {
            for t in 0..4u8 {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..50 {
                        write_file(path, &[t; 64]).unwrap();
                    }
                });
            }
        });
        let bytes = fs::read(&path).unwrap();
        assert!(bytes.len() == 64 && bytes.iter().all(|b| *b == bytes[0]));
        assert_eq!(entries(&dir), ["row.txt"]);
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_folder_is_replaced_only_when_filling_succeeds() {
        let dir = scratch("dir");
        let path = dir.join("checkpoint");
        replace_dir(&path, |d| Ok(fs::write(d.join("a"), "1")?)).unwrap();
        replace_dir(&path, |d| Ok(fs::write(d.join("b"), "2")?)).unwrap();
        assert_eq!(entries(&path), ["b"]);
        let failed = replace_dir(&path, |d| {
            fs::write(d.join("c"), "3")?;
            anyhow::bail!("disk full")
        });
        assert!(failed.is_err());
        assert_eq!(entries(&path), ["b"]);
        assert_eq!(entries(&dir), ["checkpoint"]);
        fs::remove_dir_all(&dir).unwrap();
    }
}
