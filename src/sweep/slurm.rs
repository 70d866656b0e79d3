//! The SLURM launcher: one `sbatch --array` job whose task i runs job i.
//!
//! `submit` writes `DIR/slurm/array.sh` (the `#SBATCH` options, then a `case`
//! over `$SLURM_ARRAY_TASK_ID` holding each job's overrides), submits the jobs
//! that are not done (`--array=0-3`, or `--array=1,3` on a re-run; `%N` with
//! `--jobs N`) and records the array job id in sweep.yaml. Each task writes
//! its run's exit code to `exit_code` in its run dir; the run itself writes
//! `done` on success. `refresh` reads `squeue` (and `sacct`, where accounting
//! is on) and those files. The binary, the sweep dir and the working
//! directory must be on a filesystem the compute nodes share.

use super::{Status, Sweep};
use crate::config::ConfigError;
use anyhow::{bail, Context, Result};
use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

/// Shell-quote one word: `'...'` with `'` written as `'\''`.
pub fn quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

/// `[0, 1, 2, 5, 7, 8]` → `0-2,5,7-8` (SLURM's array syntax).
pub fn index_list(indices: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if j > i { format!("{}-{}", indices[i], indices[j]) } else { indices[i].to_string() });
        i = j + 1;
    }
    parts.join(",")
}

/// The inverse of [`index_list`], tolerant of squeue's `[..]` and `%N`.
pub fn parse_index_list(text: &str) -> Vec<usize> {
    let text = text.trim_matches(['[', ']']);
    let text = text.split('%').next().unwrap_or("");
    let mut out = Vec::new();
    for part in text.split(',') {
        match part.split_once('-') {
            Some((a, b)) => {
                if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                    out.extend(a..=b);
                }
            }
            None => out.extend(part.parse::<usize>().ok()),
        }
    }
    out
}

/// The batch script: task i runs job i.
pub fn script(sweep: &Sweep, dir: &Path, exe: &Path) -> Result<String, ConfigError> {
    let slurm = sweep.launcher.slurm.clone().unwrap_or_default();
    let name = Path::new(&sweep.config).file_stem().and_then(|s| s.to_str()).unwrap_or("sweep");
    let mut options = vec![
        format!("--job-name=hammerlab-{name}"),
        format!("--output={}/slurm/%A_%a.out", dir.display()),
        format!("--cpus-per-task={}", slurm.cpus_per_task.unwrap_or(sweep.launcher.threads_per_job)),
    ];
    options.extend(slurm.partition.map(|p| format!("--partition={p}")));
    options.extend(slurm.time.map(|t| format!("--time={t}")));
    options.extend(slurm.mem.map(|m| format!("--mem={m}")));
    options.extend(slurm.sbatch_args);
    if let Some(bad) = options.iter().find(|o| o.contains(char::is_whitespace)) {
        return Err(ConfigError::new(format!("SLURM option '{bad}' contains whitespace")));
    }
    let mut s = String::from("#!/bin/bash\n# Written by hammerlab: SLURM array task i runs job i of sweep.yaml.\n");
    for o in &options {
        s.push_str(&format!("#SBATCH {o}\n"));
    }
    s.push_str("set -u\ncase \"$SLURM_ARRAY_TASK_ID\" in\n");
    for job in &sweep.jobs {
        let words: Vec<String> = job.overrides.iter().map(|o| quote(o)).collect();
        s.push_str(&format!(
            "  {}) run_dir={}; config={}; set -- {} ;;\n",
            job.index,
            quote(&job.dir(dir).display().to_string()),
            quote(sweep.config_of(job)),
            words.join(" ")
        ));
    }
    s.push_str("  *) echo \"sweep has no job $SLURM_ARRAY_TASK_ID\" >&2; exit 2 ;;\nesac\n");
    s.push_str(&format!(
        r#"if [ -e "$run_dir/done" ]; then echo "job $SLURM_ARRAY_TASK_ID was done before; skipped"; exit 0; fi
mkdir -p "$run_dir" && cd {cwd} || exit 1
export HAMMERLAB_PLAIN=1 HAMMERLAB_CFGS={cfgs} RAYON_NUM_THREADS={threads}
rm -f "$run_dir/exit_code"
# On scancel or the time limit the run gets SIGTERM and stops cleanly; the
# trap keeps this shell alive to record its exit code.
trap : TERM INT
# resume=true: a resubmitted job continues from its last snapshot.
{exe} --config "$config" "$@" "run_dir=$run_dir" resume=true >>"$run_dir/stdout.txt" 2>>"$run_dir/stderr.txt"
code=$?
echo "$code" >"$run_dir/exit_code"
exit "$code"
"#,
        cwd = quote(&sweep.cwd.display().to_string()),
        cfgs = quote(&sweep.cfgs.display().to_string()),
        threads = sweep.launcher.threads_per_job,
        exe = quote(&exe.display().to_string()),
    ));
    Ok(s)
}

/// Submit the jobs that are not done as one array job.
pub fn submit(sweep: &mut Sweep, dir: &Path) -> Result<()> {
    let todo: Vec<usize> = sweep.jobs.iter().filter(|j| j.status != Status::Done).map(|j| j.index).collect();
    if todo.is_empty() {
        println!("sweep: all {} done; results in {}", crate::logging::count(sweep.jobs.len(), "job"), dir.display());
        return Ok(());
    }
    let exe = std::env::current_exe().context("cannot find this program's path")?;
    let text = script(sweep, dir, &exe)?;
    let slurm_dir = dir.join("slurm");
    std::fs::create_dir_all(&slurm_dir).with_context(|| format!("cannot create {}", slurm_dir.display()))?;
    let path = slurm_dir.join("array.sh");
    std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    for &i in &todo {
        let run_dir = sweep.jobs[i].dir(dir);
        std::fs::create_dir_all(&run_dir).with_context(|| format!("cannot create {}", run_dir.display()))?;
        let _ = std::fs::remove_file(run_dir.join("exit_code"));
    }
    let mut array = index_list(&todo);
    if let Some(n) = sweep.launcher.jobs {
        array.push_str(&format!("%{n}"));
    }
    let out = Command::new("sbatch")
        .arg("--parsable")
        .arg(format!("--array={array}"))
        .arg(&path)
        .output()
        .context("cannot run sbatch (is SLURM installed? tests/slurm_setup.sh sets up a single-node cluster)")?;
    if !out.status.success() {
        bail!("sbatch failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: {}", stdout.trim());
    }
    for &i in &todo {
        let job = &mut sweep.jobs[i];
        job.status = Status::Pending;
        job.exit_code = None;
        job.slurm_job = Some(format!("{id}_{i}"));
    }
    sweep.launcher.slurm.get_or_insert_with(Default::default).job_ids.push(id.clone());
    sweep.save(dir)?;
    println!(
        "sweep: submitted SLURM array job {id} ({} task{}, --array={array}); follow it with `hammerlab sweep status {}`",
        todo.len(),
        if todo.len() == 1 { "" } else { "s" },
        dir.display()
    );
    Ok(())
}

/// `(array job id, task)` → state, for this user's jobs in the queue.
fn squeue() -> Result<HashMap<(String, usize), String>> {
    let out = Command::new("squeue")
        .args(["--me", "-h", "-r", "-o", "%F|%K|%T"])
        .output()
        .context("cannot run squeue (is SLURM installed?)")?;
    if !out.status.success() {
        bail!("squeue failed: {}", String::from_utf8_lossy(&out.stderr).trim());
    }
    let mut map = HashMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if let [id, tasks, state] = f[..] {
            for t in parse_index_list(tasks) {
                map.insert((id.to_string(), t), state.to_string());
            }
        }
    }
    Ok(map)
}

/// `ID_TASK` → (state, exit code) from sacct; empty where accounting is off.
fn sacct(ids: &[String]) -> HashMap<String, (String, Option<i32>)> {
    let mut map = HashMap::new();
    let Ok(out) =
        Command::new("sacct").args(["-n", "-P", "-X", "-o", "JobID,State,ExitCode", "-j", &ids.join(",")]).output()
    else {
        return map;
    };
    if !out.status.success() {
        return map;
    }
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if let [id, state, code] = f[..] {
            let code = code.split(':').next().and_then(|c| c.parse().ok());
            map.insert(id.to_string(), (state.to_string(), code));
        }
    }
    map
}

/// Update each job's status from the queue, sacct and its run dir's markers.
pub fn refresh(sweep: &mut Sweep, dir: &Path) -> Result<()> {
    let ids = sweep.launcher.slurm.as_ref().map(|s| s.job_ids.clone()).unwrap_or_default();
    let queue = if ids.is_empty() { HashMap::new() } else { squeue()? };
    let acct = if ids.is_empty() { HashMap::new() } else { sacct(&ids) };
    for i in 0..sweep.jobs.len() {
        let run_dir = sweep.jobs[i].dir(dir);
        let job = &mut sweep.jobs[i];
        if run_dir.join("done").is_file() {
            job.status = Status::Done;
            job.exit_code = Some(0);
            continue;
        }
        let Some(task) = job.slurm_job.clone() else { continue };
        let key = task.rsplit_once('_').and_then(|(id, t)| Some((id.to_string(), t.parse::<usize>().ok()?)));
        if let Some(state) = key.and_then(|k| queue.get(&k)) {
            job.status =
                if matches!(state.as_str(), "PENDING" | "CONFIGURING" | "REQUEUED" | "REQUEUE_HOLD" | "SUSPENDED") {
                    Status::Pending
                } else {
                    Status::Running
                };
            continue;
        }
        let code = std::fs::read_to_string(run_dir.join("exit_code")).ok().and_then(|t| t.trim().parse::<i32>().ok());
        let (state, acct_code) = acct.get(&task).cloned().unwrap_or_default();
        job.exit_code = code.or(acct_code);
        job.status = match (code, state.as_str()) {
            (Some(130 | 143), _) => Status::Interrupted,
            (None, s) if s.starts_with("CANCELLED") => Status::Interrupted,
            // Left the queue: it ran and failed, or was killed before it could say.
            _ => Status::Failed,
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_lists_round_trip() {
        let v = vec![0, 1, 2, 5, 7, 8];
        assert_eq!(index_list(&v), "0-2,5,7-8");
        assert_eq!(parse_index_list("0-2,5,7-8"), v);
        assert_eq!(parse_index_list("[2-3%1]"), vec![2, 3]);
        assert_eq!(parse_index_list("N/A"), Vec::<usize>::new());
    }

    #[test]
    fn quoting() {
        assert_eq!(quote("name='a,b'"), r"'name='\''a,b'\'''");
    }
}
