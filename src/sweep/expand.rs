//! Hydra's basic sweeper: `key=a,b,c` and `key=range(start,stop[,step])`
//! expand into one job per element of the cartesian product of all
//! overrides, the first override varying slowest (as `itertools.product`).
//!
//! Commas split only at the top level of a value: inside quotes
//! (`name='a,b'`) or brackets (`hand_init=[0,0.4,0.2]`, `range(1,4)`) they
//! belong to the element. `range` is Python's: integers, end exclusive, step 1
//! unless given, `range(stop)` starts at 0.

use crate::config::ConfigError;

fn err<T>(msg: impl Into<String>) -> Result<T, ConfigError> {
    Err(ConfigError::new(msg))
}

/// The values one override sweeps over: `key=a,b` gives `["key=a", "key=b"]`;
/// an override without a list (`key=a`, `~key`) gives itself alone.
pub fn expand_override(text: &str) -> Result<Vec<String>, ConfigError> {
    let Some((key, value)) = text.split_once('=') else {
        return Ok(vec![text.to_string()]);
    };
    let mut out = Vec::new();
    for element in split_top_level(value).map_err(|e| ConfigError::new(format!("override '{text}': {}", e.message)))? {
        match parse_range(element.trim()) {
            Some(range) => {
                let values = range.map_err(|e| ConfigError::new(format!("override '{text}': {}", e.message)))?;
                out.extend(values.into_iter().map(|v| format!("{key}={v}")));
            }
            None => out.push(format!("{key}={element}")),
        }
    }
    Ok(out)
}

/// Every job's override list, in cartesian order (last override fastest).
pub fn expand(overrides: &[String]) -> Result<Vec<Vec<String>>, ConfigError> {
    let mut jobs: Vec<Vec<String>> = vec![Vec::new()];
    for o in overrides {
        let values = expand_override(o)?;
        jobs = jobs
            .iter()
            .flat_map(|prefix| {
                values.iter().map(move |v| {
                    let mut job = prefix.clone();
                    job.push(v.clone());
                    job
                })
            })
            .collect();
    }
    Ok(jobs)
}

/// Split at commas outside quotes and brackets. An empty element (`a,,b`,
/// a trailing comma) is an error, as is an unclosed quote or bracket; a value
/// without commas is one element, even if empty (`key=`).
pub fn split_top_level(value: &str) -> Result<Vec<&str>, ConfigError> {
    let mut parts = Vec::new();
    let mut depth: Vec<char> = Vec::new();
    let mut quote: Option<char> = None;
    let mut start = 0;
    for (i, c) in value.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '\'' | '"' => quote = Some(c),
                '[' => depth.push(']'),
                '{' => depth.push('}'),
                '(' => depth.push(')'),
                ']' | '}' | ')' => match depth.pop() {
                    Some(close) if close == c => {}
                    _ => return err(format!("unbalanced '{c}' in '{value}'")),
                },
                ',' if depth.is_empty() => {
                    parts.push(&value[start..i]);
                    start = i + 1;
                }
                _ => {}
            },
        }
    }
    if let Some(q) = quote {
        return err(format!("unclosed {q} in '{value}'"));
    }
    if let Some(c) = depth.last() {
        return err(format!("missing '{c}' in '{value}'"));
    }
    parts.push(&value[start..]);
    if parts.len() > 1 && parts.iter().any(|p| p.trim().is_empty()) {
        return err(format!("empty element in the list '{value}'"));
    }
    Ok(parts)
}

/// `range(...)`: `None` if the element is not a range call, else its values.
fn parse_range(element: &str) -> Option<Result<Vec<i64>, ConfigError>> {
    let inner = element.strip_prefix("range(")?.strip_suffix(')')?;
    Some(range_values(inner))
}

fn range_values(inner: &str) -> Result<Vec<i64>, ConfigError> {
    let args: Vec<i64> = inner
        .split(',')
        .map(|a| {
            let a = a.trim();
            a.parse::<i64>().map_err(|_| ConfigError::new(format!("range({inner}): '{a}' is not an integer")))
        })
        .collect::<Result<_, _>>()?;
    let (start, stop, step) = match args[..] {
        [stop] => (0, stop, 1),
        [start, stop] => (start, stop, 1),
        [start, stop, step] => (start, stop, step),
        _ => return err(format!("range({inner}): expected range(stop), range(start,stop) or range(start,stop,step)")),
    };
    if step == 0 {
        return err(format!("range({inner}): step must not be 0"));
    }
    let mut values = Vec::new();
    let mut v = start;
    while (step > 0 && v < stop) || (step < 0 && v > stop) {
        values.push(v);
        v += step;
    }
    if values.is_empty() {
        return err(format!("range({inner}) is empty"));
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_pythons() {
        assert_eq!(range_values("1,4").unwrap(), vec![1, 2, 3]);
        assert_eq!(range_values("0, 10, 2").unwrap(), vec![0, 2, 4, 6, 8]);
        assert_eq!(range_values("3").unwrap(), vec![0, 1, 2]);
        assert_eq!(range_values("5,0,-2").unwrap(), vec![5, 3, 1]);
        assert!(range_values("1,1").is_err());
        assert!(range_values("1,4,0").is_err());
        assert!(range_values("1.5,4").is_err());
    }

    #[test]
    fn splits_only_at_top_level() {
        assert_eq!(split_top_level("1,2").unwrap(), vec!["1", "2"]);
        assert_eq!(split_top_level("'a,b',c").unwrap(), vec!["'a,b'", "c"]);
        assert_eq!(split_top_level("[0,0.4],[1,2]").unwrap(), vec!["[0,0.4]", "[1,2]"]);
        assert_eq!(split_top_level("{a: 1, b: 2}").unwrap(), vec!["{a: 1, b: 2}"]);
        assert_eq!(split_top_level("").unwrap(), vec![""]);
        assert!(split_top_level("[1,2").is_err());
        assert!(split_top_level("'a").is_err());
        assert!(split_top_level("1,,2").is_err());
    }
}
