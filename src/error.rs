//! The errors a run can end with, and the exit code each one means:
//! 2 for a usage or config error (nothing was written), 130 for Ctrl-C or
//! SIGTERM (the rows written so far are valid), 1 for anything else.

use std::fmt;

/// A bad config or command line: a misspelt key, a value of the wrong type or
/// out of range, an unknown config. `key` names the dotted key when there is one.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    pub key: Option<String>,
    pub message: String,
}

impl ConfigError {
    /// An error that is not about one key (a missing file, a YAML syntax error).
    pub fn new(message: impl Into<String>) -> Self {
        ConfigError { key: None, message: message.into() }
    }

    /// An error about the value at dotted key `key`; the message names it.
    pub fn at(key: &str, message: impl fmt::Display) -> Self {
        ConfigError { key: Some(key.to_string()), message: format!("{key}: {message}") }
    }

    /// The same error with `prefix: ` before its message (the key is kept).
    pub fn context(self, prefix: impl fmt::Display) -> Self {
        ConfigError { key: self.key, message: format!("{prefix}: {}", self.message) }
    }
}

/// `Err(ConfigError)` naming `key` unless `ok`.
pub fn require(ok: bool, key: &str, what: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::at(key, what))
    }
}

thread_local! {
    /// While [`recorded_ranges`] runs: every `(key, interval)` [`within`] checks.
    static RANGES: std::cell::RefCell<Option<Vec<(String, String)>>> = const { std::cell::RefCell::new(None) };
}

/// Run `f` (a config's checks) and return, besides its result, every key and
/// interval [`within`] checked on the way: the documented range of each key
/// (`hammerlab --config NAME --print-ranges`; the test over every shipped
/// config's keys reads them).
pub fn recorded_ranges<T>(f: impl FnOnce() -> T) -> (T, Vec<(String, String)>) {
    RANGES.with(|r| *r.borrow_mut() = Some(Vec::new()));
    let out = f();
    let ranges = RANGES.with(|r| r.borrow_mut().take()).unwrap_or_default();
    (out, ranges)
}

/// [`within`] for a count: `v` at least `min` (`"[min, inf)"`).
pub fn at_least(key: &str, v: impl Into<f64>, min: u32) -> Result<(), ConfigError> {
    within(key, v.into(), &format!("[{min}, inf)"))
}

/// `Err(ConfigError)` unless `v` lies in `interval`, written as in
/// mathematics: `"(0, inf)"`, `"[0, 1]"`, `"(0, 1]"`. NaN lies in none.
pub fn within(key: &str, v: f64, interval: &str) -> Result<(), ConfigError> {
    RANGES.with(|r| {
        if let Some(list) = r.borrow_mut().as_mut() {
            if !list.iter().any(|(k, _)| k == key) {
                list.push((key.to_string(), interval.to_string()));
            }
        }
    });
    fn bad_spec(interval: &str) -> ! {
        panic!("interval '{interval}' is not of the form (a, b] / [a, b)")
    }
    let (open_lo, open_hi) = match (interval.chars().next(), interval.chars().last()) {
        (Some(a @ ('(' | '[')), Some(b @ (')' | ']'))) => (a == '(', b == ')'),
        _ => bad_spec(interval),
    };
    let inner = &interval[1..interval.len() - 1];
    let Some((lo, hi)) = inner.split_once(',') else { bad_spec(interval) };
    let bound = |t: &str| match t.trim() {
        "inf" => f64::INFINITY,
        "-inf" => f64::NEG_INFINITY,
        t => t.parse().unwrap_or_else(|_| bad_spec(interval)),
    };
    let (lo, hi) = (bound(lo), bound(hi));
    let above = if open_lo { v > lo } else { v >= lo };
    let below = if open_hi { v < hi } else { v <= hi };
    if above && below && !v.is_nan() {
        Ok(())
    } else {
        let interval = interval.replace("inf", "∞");
        Err(ConfigError { key: Some(key.to_string()), message: format!("{key}={v}: must be in {interval}") })
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "config error: {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// The error a loop returns when it stops on Ctrl-C or SIGTERM.
#[derive(Debug)]
pub struct Interrupted;

impl fmt::Display for Interrupted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "interrupted by the user; rows written so far are valid")
    }
}

impl std::error::Error for Interrupted {}

/// The process exit code for an error that ended a command.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.downcast_ref::<ConfigError>().is_some() {
        2
    } else if e.downcast_ref::<Interrupted>().is_some() {
        130
    } else {
        1
    }
}

/// An error chain on one line, `outer: inner: cause`, dropping a cause whose
/// text the line already holds.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut out: Vec<String> = Vec::new();
    for p in e.chain().map(|c| c.to_string().replace('\n', " ")) {
        if out.last().is_none_or(|l| !l.contains(&p)) {
            out.push(p);
        }
    }
    out.join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_lines() {
        let e: anyhow::Error = ConfigError::at("agent.lr", "must be > 0").into();
        assert_eq!(exit_code(&e), 2);
        assert_eq!(one_line(&e), "config error: agent.lr: must be > 0");
        assert_eq!(exit_code(&anyhow::Error::from(Interrupted)), 130);
        let e = anyhow::anyhow!("disk full").context("cannot write train.csv");
        assert_eq!(exit_code(&e), 1);
        assert_eq!(one_line(&e), "cannot write train.csv: disk full");
    }

    #[test]
    fn intervals() {
        assert!(within("a", 0.5, "(0, 1)").is_ok());
        assert!(within("a", 1.0, "(0, 1]").is_ok());
        assert!(within("a", 0.0, "(0, 1]").is_err());
        assert!(within("a", 1e300, "(0, inf)").is_ok());
        assert!(within("a", f64::INFINITY, "(0, inf)").is_err());
        assert!(within("a", f64::NAN, "[0, inf)").is_err());
        let e = within("agent.lr", -1.0, "(0, inf)").unwrap_err();
        assert_eq!((e.key.as_deref(), e.message.as_str()), (Some("agent.lr"), "agent.lr=-1: must be in (0, ∞)"));
    }
}
