//! Files a node keeps across restarts (its model): atomic saves, the leftovers of
//! interrupted ones, `~/` in a configured path. Both nodes keep a model file
//! (`operator_node`'s learned model, `remote_node`'s last model in use), so this
//! is shared plumbing, not either node's policy.

use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// `text` as a path, a leading `~/` replaced by `home` (kept as it is without a
/// home directory).
pub fn expand_home(text: &str, home: Option<&Path>) -> PathBuf {
    match (text.strip_prefix("~/"), home) {
        (Some(rest), Some(home)) => home.join(rest),
        _ => PathBuf::from(text),
    }
}

/// The home directory of this process (`$HOME`), if set and not empty.
pub fn home_dir() -> Option<PathBuf> {
    std::env::var_os("HOME")
        .filter(|h| !h.is_empty())
        .map(PathBuf::from)
}

/// Writes `text` to `path` atomically: a temporary file in the same directory,
/// fsync, rename over `path`, fsync the directory. A crash at any point leaves
/// either the old file or the new one, never a mix. Creates the directory.
pub fn save_atomic(path: &Path, text: &str) -> io::Result<()> {
    let dir = parent(path);
    fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let written = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written?;
    sync_dir(path)
}

/// Renames `path` to `<path>.<kind>-<unix_secs>` (with `-1`, `-2`, … if taken);
/// returns the new name.
pub fn set_aside(path: &Path, kind: &str, unix_secs: u64) -> io::Result<PathBuf> {
    let base = format!("{}.{kind}-{unix_secs}", path.display());
    let mut target = PathBuf::from(&base);
    let mut n = 0;
    while target.exists() {
        n += 1;
        target = PathBuf::from(format!("{base}-{n}"));
    }
    fs::rename(path, &target)?;
    sync_dir(path)?;
    Ok(target)
}

/// Removes what interrupted saves of `path` left behind: `.<name>.tmp-<pid>`
/// files in its directory whose process is gone (a `kill -9` between write and
/// rename leaves one, up to a whole model each). A temporary file of a process
/// still running (`/proc/<pid>` exists; another node saving the same file) is
/// kept, and so is anything not named exactly so. Returns the files removed.
pub fn remove_stale_temps(path: &Path) -> io::Result<Vec<PathBuf>> {
    let Some(name) = path.file_name() else {
        return Ok(Vec::new());
    };
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    let dir = parent(path);
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut removed = Vec::new();
    for entry in entries {
        let entry = entry?;
        let file = entry.file_name();
        let Some(pid) = file
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if !alive && entry.file_type()?.is_file() {
            fs::remove_file(entry.path())?;
            removed.push(entry.path());
        }
    }
    Ok(removed)
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Flushes the directory entry of `path` (after a rename or a create) to disk.
pub fn sync_dir(path: &Path) -> io::Result<()> {
    File::open(parent(path))?.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_temporary_files_are_removed_and_others_kept() {
        let dir = std::env::temp_dir().join(format!("persist-temps-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("model.json");
        fs::write(&path, "{}").unwrap();
        // pid 2^31 - 2 never runs (pid_max is at most 2^22).
        let dead = dir.join(".model.json.tmp-2147483646");
        let mine = dir.join(format!(".model.json.tmp-{}", std::process::id()));
        let other = dir.join(".other.json.tmp-2147483646");
        let odd = dir.join(".model.json.tmp-notapid");
        for f in [&dead, &mine, &other, &odd] {
            fs::write(f, "partial").unwrap();
        }
        let removed = remove_stale_temps(&path).unwrap();
        assert_eq!(removed, vec![dead.clone()]);
        assert!(!dead.exists() && mine.exists() && other.exists() && odd.exists());
        assert!(path.exists());
        // No directory yet: nothing to do.
        assert!(remove_stale_temps(&dir.join("none").join("model.json"))
            .unwrap()
            .is_empty());
        fs::remove_dir_all(&dir).unwrap();
    }
    #[test]
    fn a_save_replaces_the_file_whole_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("files-save-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let path = dir.join("sub").join("model.json");
        save_atomic(&path, "first").unwrap();
        save_atomic(&path, "second").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "second");
        let names: Vec<_> = fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(names.len(), 1, "only the file itself");
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn home_is_expanded_only_at_the_start() {
        let home = Path::new("/home/op");
        assert_eq!(
            expand_home("~/.ros/m.json", Some(home)),
            home.join(".ros/m.json")
        );
        assert_eq!(
            expand_home("/abs/~/m.json", Some(home)),
            PathBuf::from("/abs/~/m.json")
        );
        assert_eq!(expand_home("~/m.json", None), PathBuf::from("~/m.json"));
    }
}
