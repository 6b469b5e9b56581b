//! Running a campaign on a SLURM cluster: the job-array script, and the
//! file patterns that name a campaign's shard databases.
//!
//! Each array task runs one shard into its own SQLite file. One file for
//! all tasks would need SQLite's locking across hosts: WAL mode keeps its
//! index in shared memory, which exists only on one host, and the POSIX
//! locks of a rollback journal are unreliable over NFS.

use std::path::{Path, PathBuf};

/// What the job-array script needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayScript {
    /// Campaign name (the job name is `grainsweep-NAME`).
    pub campaign: String,
    /// The grainsweep binary, absolute.
    pub binary: PathBuf,
    /// The spec the tasks run, absolute.
    pub spec: PathBuf,
    /// Directory of the shard databases and logs, absolute.
    pub dir: PathBuf,
    /// Array tasks.
    pub shards: usize,
    /// Time limit `[D-]HH:MM:SS`, if any.
    pub time: Option<String>,
    /// Partition, if any.
    pub partition: Option<String>,
    /// CPUs per task.
    pub cpus_per_task: usize,
    /// Seconds before the time limit at which the task gets SIGTERM.
    pub signal_seconds: u64,
}

/// Seconds of a SLURM time limit written `[D-]HH:MM:SS`.
pub fn parse_time_limit(text: &str) -> Result<u64, String> {
    let bad = || {
        format!("'{text}' is not a time limit of the form HH:MM:SS or D-HH:MM:SS, e.g. 23:30:00")
    };
    let (days, clock) = match text.split_once('-') {
        Some((d, rest)) => (d.parse::<u64>().map_err(|_| bad())?, rest),
        None => (0, text),
    };
    let parts: Vec<&str> = clock.split(':').collect();
    let [h, m, s] = parts[..] else {
        return Err(bad());
    };
    let field = |x: &str, max: u64| -> Result<u64, String> {
        let v: u64 = x.parse().map_err(|_| bad())?;
        if v >= max || x.is_empty() {
            Err(bad())
        } else {
            Ok(v)
        }
    };
    let hours_max = if days > 0 { 24 } else { u64::MAX };
    let total = days * 86_400 + field(h, hours_max)? * 3600 + field(m, 60)? * 60 + field(s, 60)?;
    if total == 0 {
        return Err(format!("'{text}': a time limit of 0 lets nothing run"));
    }
    Ok(total)
}

/// A word quoted for the shell.
fn quoted(text: &str) -> String {
    format!("'{}'", text.replace('\'', r"'\''"))
}

fn quoted_path(path: &Path) -> String {
    quoted(&path.display().to_string())
}

/// The path of shard `i`'s database under `dir`.
pub fn shard_database(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("shard-{index}.sqlite"))
}

impl ArrayScript {
    /// The sbatch script. Task I runs `grainsweep run SPEC --shard I/N`
    /// into `DIR/shard-I.sqlite`; the shell `exec`s grainsweep, so the
    /// SIGTERM that `--signal=B:TERM@S` sends to the batch shell before the
    /// time limit reaches it: it checkpoints its jobs and exits with 130,
    /// and the same task submitted again (or requeued) resumes them.
    pub fn render(&self) -> String {
        let n = self.shards;
        let dir = &self.dir;
        let mut s = String::new();
        s.push_str("#!/bin/bash\n");
        s.push_str(&format!(
            "# grainsweep campaign '{}' as a SLURM job array of {n} task(s), written by `grainsweep slurm`.\n",
            self.campaign
        ));
        s.push_str(&format!(
            "# Task I runs shard I/{n} of the jobs (balanced by estimated cost) into\n\
             # {}/shard-I.sqlite: one SQLite file per task, never one for all.\n",
            dir.display()
        ));
        s.push_str("#\n");
        s.push_str(&format!(
            "#   submit:    sbatch {}\n",
            quoted_path(&self.path())
        ));
        s.push_str(&format!(
            "#   progress:  {} status --db {}\n",
            quoted_path(&self.binary),
            quoted_path(&dir.join("shard-*.sqlite"))
        ));
        s.push_str(&format!(
            "#   at the end: {} merge {} {}\n",
            quoted_path(&self.binary),
            quoted_path(&dir.join(format!("{}.sqlite", self.campaign))),
            shard_glob(dir)
        ));
        s.push_str(&format!(
            "#\n# {} s before the time limit SLURM sends SIGTERM to the task, which\n\
             # checkpoints its running jobs and exits with 130. Submitting this script\n\
             # again (or `scontrol requeue JOBID_TASK`) resumes every unfinished shard\n\
             # from its checkpoints; finished shards find nothing to do. Resubmit some\n\
             # tasks only with e.g. `sbatch --array=1,3 {}`.\n",
            self.signal_seconds,
            quoted_path(&self.path())
        ));
        s.push_str(&format!(
            "#SBATCH --job-name=grainsweep-{}\n",
            self.campaign
        ));
        s.push_str(&format!("#SBATCH --array=0-{}\n", n - 1));
        s.push_str(&format!("#SBATCH --cpus-per-task={}\n", self.cpus_per_task));
        s.push_str("#SBATCH --ntasks=1\n");
        if let Some(t) = &self.time {
            s.push_str(&format!("#SBATCH --time={t}\n"));
        }
        if let Some(p) = &self.partition {
            s.push_str(&format!("#SBATCH --partition={p}\n"));
        }
        s.push_str(&format!(
            "#SBATCH --signal=B:TERM@{}\n",
            self.signal_seconds
        ));
        s.push_str("#SBATCH --requeue\n");
        s.push_str("#SBATCH --open-mode=append\n");
        s.push_str(&format!(
            "#SBATCH --output={}\n",
            dir.join("logs").join("%x-%a.out").display()
        ));
        s.push_str("set -eu\n");
        s.push_str(&format!(
            "exec {} run {} --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" \\\n    --db {}\"/shard-${{SLURM_ARRAY_TASK_ID}}.sqlite\" --jobs {}\n",
            quoted_path(&self.binary),
            quoted_path(&self.spec),
            quoted_path(dir),
            self.cpus_per_task
        ));
        s
    }

    /// Where the script goes.
    pub fn path(&self) -> PathBuf {
        self.dir.join(format!("{}.sbatch", self.campaign))
    }
}

/// The shard databases of `dir` as a shell pattern.
fn shard_glob(dir: &Path) -> String {
    format!("{}/shard-*.sqlite", quoted_path(dir))
}

/// Whether `name` matches the pattern `pattern`, in which `*` stands for any
/// characters and `?` for one.
fn matches(pattern: &[char], name: &[char]) -> bool {
    match pattern.split_first() {
        None => name.is_empty(),
        Some(('*', rest)) => (0..=name.len()).any(|k| matches(rest, &name[k..])),
        Some(('?', rest)) => !name.is_empty() && matches(rest, &name[1..]),
        Some((c, rest)) => name.first() == Some(c) && matches(rest, &name[1..]),
    }
}

/// The files a `--db` value names: the path itself, or, when its file name
/// holds `*` or `?`, the files of its directory that match, in order.
pub fn expand_pattern(path: &Path) -> Result<Vec<PathBuf>, String> {
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return Ok(vec![path.to_path_buf()]);
    };
    if !name.contains(['*', '?']) {
        return Ok(vec![path.to_path_buf()]);
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if dir.to_string_lossy().contains(['*', '?']) {
        return Err(format!(
            "'{}': only the file name may hold * or ?",
            path.display()
        ));
    }
    let pattern: Vec<char> = name.chars().collect();
    let entries = std::fs::read_dir(&dir)
        .map_err(|e| format!("'{}': cannot list {}: {e}", path.display(), dir.display()))?;
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter(|e| {
            e.file_name()
                .to_str()
                .is_some_and(|n| matches(&pattern, &n.chars().collect::<Vec<_>>()))
        })
        .map(|e| path.with_file_name(e.file_name()))
        .collect();
    // shard-2 before shard-10: by the digits' value, then by name.
    found.sort_by_key(|p| {
        let n = p.file_name().map(|n| n.to_string_lossy().to_string());
        let digits: String = n
            .as_deref()
            .unwrap_or("")
            .chars()
            .filter(|c| c.is_ascii_digit())
            .collect();
        (digits.len(), digits, n)
    });
    if found.is_empty() {
        return Err(format!("'{}': no file matches", path.display()));
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_limits() {
        assert_eq!(parse_time_limit("01:00:00"), Ok(3600));
        assert_eq!(parse_time_limit("00:01:30"), Ok(90));
        assert_eq!(parse_time_limit("2-03:00:00"), Ok(2 * 86_400 + 3 * 3600));
        assert_eq!(parse_time_limit("48:00:00"), Ok(48 * 3600));
        for bad in ["1:00", "01:60:00", "x", "1-25:00:00", "00:00:00", "::"] {
            assert!(parse_time_limit(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn wildcards() {
        let m = |p: &str, n: &str| {
            matches(
                &p.chars().collect::<Vec<_>>(),
                &n.chars().collect::<Vec<_>>(),
            )
        };
        assert!(m("shard-*.sqlite", "shard-0.sqlite"));
        assert!(m("shard-*.sqlite", "shard-12.sqlite"));
        assert!(!m("shard-*.sqlite", "shard-1.sqlite-wal"));
        assert!(m("shard-?.sqlite", "shard-3.sqlite"));
        assert!(!m("shard-?.sqlite", "shard-13.sqlite"));
    }

    #[test]
    fn patterns_list_matching_files_in_numeric_order() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "shard-10.sqlite",
            "shard-2.sqlite",
            "shard-2.sqlite-wal",
            "other.sqlite",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        let found = expand_pattern(&dir.path().join("shard-*.sqlite")).unwrap();
        let names: Vec<_> = found
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
            .collect();
        assert_eq!(names, ["shard-2.sqlite", "shard-10.sqlite"]);
        let plain = dir.path().join("other.sqlite");
        assert_eq!(expand_pattern(&plain).unwrap(), vec![plain]);
        assert!(expand_pattern(&dir.path().join("none-*.sqlite"))
            .unwrap_err()
            .contains("no file matches"));
    }
}
