//! Output safety shared by every command that writes a file: an output never replaces one
//! of the command's inputs (compared as resolved paths and as inodes, so `./A.mcap`, a
//! symbolic link or a hard link to the input are caught), an existing recording is not
//! replaced without `--force`, and a run folder holds one run.
//!
//! ```
//! use protocol::files::{distinct, FileError};
//! let dir = std::env::temp_dir().join(format!("files-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let a = dir.join("A.mcap");
//! std::fs::write(&a, b"x").unwrap();
//! let dotted = dir.join(".").join("A.mcap");
//! assert!(matches!(distinct("FILE", &a, "-o", &dotted), Err(FileError::SameAsInput { .. })));
//! assert!(distinct("FILE", &a, "-o", &dir.join("B.json")).is_ok());
//! std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

/// Replaces `path` with `bytes` through `tmp` (written, synced, then renamed over
/// `path`): a crash or a kill at any moment leaves either the old file or the new one
/// whole, never half of either. `tmp` must be on the same file system (beside `path`).
pub fn replace_atomically(path: &Path, tmp: &Path, bytes: &[u8]) -> std::io::Result<()> {
    std::fs::File::create(tmp).and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))?;
    std::fs::rename(tmp, path)
}

/// Why an output was refused.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The output is one of the inputs.
    #[error(
        "{out_flag} {output}: the same file as {in_flag} {input}; writing it would destroy what that holds — choose another {out_flag}"
    )]
    SameAsInput {
        /// The input's flag (or argument name).
        in_flag: String,
        /// The input, as given.
        input: String,
        /// The output's flag.
        out_flag: String,
        /// The output, as given.
        output: String,
    },
    /// The output exists and would be replaced.
    #[error("{flag} {path}: already exists; {hint}")]
    Exists {
        /// The output's flag.
        flag: String,
        /// The output, as given.
        path: String,
        /// What to do instead.
        hint: String,
    },
    /// A run folder that holds files.
    #[error(
        "-o {dir}: the folder is not empty ({listing}); choose a new or empty folder, or pass --force to replace an earlier run's own files (others are kept)"
    )]
    NotEmpty {
        /// The folder, as given.
        dir: String,
        /// Some of its entries.
        listing: String,
    },
    /// A run folder holding files a run does not write, with `--force`.
    #[error(
        "-o {dir}: --force replaces an earlier run's own files only, and this folder also holds {listing}; choose a new or empty folder"
    )]
    Foreign {
        /// The folder, as given.
        dir: String,
        /// The entries that are not a run's.
        listing: String,
    },
    /// Reading the file system failed.
    #[error("{path}: {cause}")]
    Io {
        /// The path.
        path: String,
        /// Cause.
        cause: std::io::Error,
    },
}

/// `p` with every symbolic link and `.`/`..` resolved; for a path that does not exist
/// yet, its resolved parent joined with its name.
pub fn resolved(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let parent = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    match (parent.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_path_buf(),
    }
}

/// Whether `a` and `b` name the same file: the same resolved path, or (both existing)
/// the same device and inode.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if resolved(a) == resolved(b) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// Refuses an output that is the input.
pub fn distinct(
    in_flag: &str,
    input: &Path,
    out_flag: &str,
    output: &Path,
) -> Result<(), FileError> {
    if same_file(input, output) {
        return Err(FileError::SameAsInput {
            in_flag: in_flag.into(),
            input: input.display().to_string(),
            out_flag: out_flag.into(),
            output: output.display().to_string(),
        });
    }
    Ok(())
}

/// Refuses an existing `path` unless `force` (a recording, a file that has no merge).
pub fn fresh(flag: &str, path: &Path, force: bool) -> Result<(), FileError> {
    if !force && std::fs::symlink_metadata(path).is_ok() {
        return Err(FileError::Exists {
            flag: flag.into(),
            path: path.display().to_string(),
            hint: "choose a new file, or pass --force to replace it".into(),
        });
    }
    Ok(())
}

/// Checks that `dir` can hold a new run: missing or empty, or, with `force`, holding
/// only files named in `own` (an earlier run's), which are then removed. Nothing is
/// removed when the folder is refused.
pub fn run_folder(dir: &Path, own: &[&str], force: bool) -> Result<(), FileError> {
    let io = |cause| FileError::Io {
        path: dir.display().to_string(),
        cause,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
            .collect::<Result<Vec<_>, _>>()
            .map_err(io)?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io(e)),
    };
    if entries.is_empty() {
        return Ok(());
    }
    let mut entries = entries;
    entries.sort();
    let show = |v: &[String]| {
        let mut s = v.iter().take(5).cloned().collect::<Vec<_>>().join(", ");
        if v.len() > 5 {
            s.push_str(&format!(" and {} more", v.len() - 5));
        }
        s
    };
    if !force {
        return Err(FileError::NotEmpty {
            dir: dir.display().to_string(),
            listing: show(&entries),
        });
    }
    let foreign: Vec<String> = entries
        .iter()
        .filter(|e| !own.contains(&e.as_str()))
        .cloned()
        .collect();
    if !foreign.is_empty() {
        return Err(FileError::Foreign {
            dir: dir.display().to_string(),
            listing: show(&foreign),
        });
    }
    for e in &entries {
        let p = dir.join(e);
        std::fs::remove_file(&p).map_err(|cause| FileError::Io {
            path: p.display().to_string(),
            cause,
        })?;
    }
    Ok(())
}

/// Checks that a file can be created in `path`'s folder (without touching `path`).
pub fn writable(flag: &str, path: &Path) -> Result<(), FileError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let probe = dir.join(format!(
        ".{}.write-check-{}",
        path.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        std::process::id()
    ));
    std::fs::write(&probe, b"").map_err(|cause| FileError::Io {
        path: format!("{flag} {}", path.display()),
        cause,
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn the_input_is_caught_through_dots_links_and_hard_links() {
        let d = dir("same");
        let a = d.join("A.mcap");
        std::fs::write(&a, b"recording").unwrap();
        let sub = d.join("sub");
        std::fs::create_dir_all(&sub).unwrap();
        assert!(same_file(&a, &sub.join("..").join("A.mcap")));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&a, d.join("link.mcap")).unwrap();
            assert!(same_file(&a, &d.join("link.mcap")));
            std::fs::hard_link(&a, d.join("hard.mcap")).unwrap();
            assert!(same_file(&a, &d.join("hard.mcap")));
        }
        assert!(!same_file(&a, &d.join("B.mcap")));
        let e = distinct("FILE", &a, "-o", &d.join("link.mcap")).unwrap_err();
        assert!(e.to_string().contains("the same file as FILE"), "{e}");
        assert_eq!(std::fs::read(&a).unwrap(), b"recording");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_run_folder_is_refused_unless_forced_and_then_only_its_own_files_go() {
        let d = dir("run");
        assert!(run_folder(&d.join("new"), &["summary.json"], false).is_ok());
        assert!(run_folder(&d, &["summary.json"], false).is_ok());
        std::fs::write(d.join("summary.json"), b"{}").unwrap();
        std::fs::write(d.join("traffic.mcap"), b"m").unwrap();
        let e = run_folder(&d, &["summary.json", "traffic.mcap"], false).unwrap_err();
        assert!(
            e.to_string()
                .contains("not empty (summary.json, traffic.mcap)"),
            "{e}"
        );
        std::fs::write(d.join("notes.txt"), b"mine").unwrap();
        let e = run_folder(&d, &["summary.json", "traffic.mcap"], true).unwrap_err();
        assert!(e.to_string().contains("also holds notes.txt"), "{e}");
        // Refused: nothing removed.
        assert!(d.join("summary.json").exists() && d.join("traffic.mcap").exists());
        std::fs::remove_file(d.join("notes.txt")).unwrap();
        run_folder(&d, &["summary.json", "traffic.mcap"], true).unwrap();
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn an_existing_file_is_kept_unless_forced() {
        let d = dir("fresh");
        let f = d.join("r.mcap");
        assert!(fresh("--record", &f, false).is_ok());
        std::fs::write(&f, b"old").unwrap();
        let e = fresh("--record", &f, false).unwrap_err();
        assert!(e.to_string().starts_with("--record "), "{e}");
        assert!(fresh("--record", &f, true).is_ok());
        assert!(writable("-o", &f).is_ok());
        assert!(writable("-o", &d.join("missing").join("x.json")).is_err());
        assert_eq!(std::fs::read(&f).unwrap(), b"old");
        let _ = std::fs::remove_dir_all(&d);
    }
}
