//! Run directories, schema-checked CSV logs, progress display and the
//! Ctrl-C flag every long loop polls.

pub mod csv;
pub mod progress;
pub mod row;
pub mod rundir;
pub mod tensorboard;

pub use self::csv::{Cell, CsvLog};
pub use progress::Progress;
pub use row::{Mean, Row, ToCell};
pub use rundir::RunDir;

use std::sync::atomic::{AtomicBool, Ordering};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Install the Ctrl-C handler (once); loops then see `interrupted()`.
pub fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            // Second Ctrl-C: the user means it.
            eprintln!("hammerlab: interrupted twice, exiting now");
            std::process::exit(130);
        }
    });
}

/// True once the user pressed Ctrl-C (or SIGTERM was delivered).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// `Err(Interrupted)` if Ctrl-C was pressed.
pub fn check_interrupt() -> anyhow::Result<()> {
    if interrupted() {
        Err(crate::error::Interrupted.into())
    } else {
        Ok(())
    }
}

/// Write `text` to stdout; a reader that went away (`| head`) ends the output
/// quietly instead of a panic (println! panics on a broken pipe).
pub fn print_out(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|_| out.flush());
}

/// stdout was closed by its reader (`hammerlab trace … | head`): the output
/// ends there, a normal end (see [`out_line`]).
#[derive(Debug)]
pub struct ClosedStdout;

impl std::fmt::Display for ClosedStdout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("stdout was closed")
    }
}

impl std::error::Error for ClosedStdout {}

/// Write one line of a command's data to stdout: `Err(ClosedStdout)` once the
/// reader went away (a broken pipe), for the command to stop on and end
/// normally, other write errors as they are (println! would panic on both).
pub fn out_line(line: &str) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}") {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(ClosedStdout.into()),
        Err(e) => Err(anyhow::Error::from(e).context("cannot write to stdout")),
    }
}

/// `r`, with a reader's closing of stdout ([`ClosedStdout`]) as a normal end.
pub fn ended_by_reader(r: anyhow::Result<()>) -> anyhow::Result<()> {
    match r {
        Err(e) if e.downcast_ref::<ClosedStdout>().is_some() => Ok(()),
        r => r,
    }
}

/// UTC wall-clock time as `YYYYmmdd-HHMMSS`.
pub fn timestamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    format_timestamp(secs)
}

/// Format Unix seconds as `YYYYmmdd-HHMMSS` (UTC).
pub fn format_timestamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Civil-from-days (proleptic Gregorian), Howard Hinnant's algorithm.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem / 60 % 60, rem % 60)
}

#[cfg(test)]
mod tests {
    #[test]
    fn timestamps() {
        assert_eq!(super::format_timestamp(0), "19700101-000000");
        assert_eq!(super::format_timestamp(1_797_153_600), "20261213-092000");
        assert_eq!(super::format_timestamp(951_825_600), "20000229-120000");
    }
}

/// `n` and the noun, singular for one: `count(1, "job")` is "1 job", `count(3, "job")` "3 jobs".
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod count_tests {
    #[test]
    fn one_is_singular() {
        assert_eq!(super::count(1, "job"), "1 job");
        assert_eq!(super::count(0, "job"), "0 jobs");
        assert_eq!(super::count(3, "running job"), "3 running jobs");
    }
}
