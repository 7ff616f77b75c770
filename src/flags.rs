//! The ranges of command-line values, checked while clap parses them: a value outside its range is
//! a malformed command line (exit 2, one line naming the flag) before any file is read, never a
//! late failure that blames a file, an abort on a huge allocation, or a silently clamped value.
//!
//! Each function returns a clap value parser (`#[arg(value_parser = flags::count(1, 100))]`); the
//! library's option structs (`fit::settings`, `model::build`, …) and the CLI's own use the same
//! ones. Floats must be finite (NaN and ±inf are refused everywhere).

use std::fmt::Display;
use std::path::PathBuf;
use std::str::FromStr;

/// A clap value parser: text → value or the reason it is out of range.
pub trait Parser<T>: Fn(&str) -> Result<T, String> + Clone + Send + Sync + 'static {}
impl<T, F: Fn(&str) -> Result<T, String> + Clone + Send + Sync + 'static> Parser<T> for F {}

/// An integer in `lo..=hi`.
pub fn int<T>(lo: T, hi: T) -> impl Parser<T>
where
    T: FromStr + PartialOrd + Display + Copy + Send + Sync + 'static,
    T::Err: Display,
{
    move |s: &str| {
        let v: T = s
            .trim()
            .parse()
            .map_err(|e| format!("not a whole number ({e})"))?;
        if v < lo || v > hi {
            return Err(format!("must be between {lo} and {hi}"));
        }
        Ok(v)
    }
}

/// A count in `lo..=hi`.
pub fn count(lo: usize, hi: usize) -> impl Parser<usize> {
    int(lo, hi)
}

/// 0 (a count's "all" or "off") or a count in `lo..=hi`.
pub fn zero_or(lo: usize, hi: usize) -> impl Parser<usize> {
    move |s: &str| {
        let v = int(0, hi)(s)?;
        if v != 0 && v < lo {
            return Err(format!("must be 0 or between {lo} and {hi}"));
        }
        Ok(v)
    }
}

fn finite(s: &str) -> Result<f64, String> {
    let v: f64 = s.trim().parse().map_err(|_| "not a number".to_string())?;
    if !v.is_finite() {
        return Err("must be a finite number".into());
    }
    Ok(v)
}

/// A finite number in `[lo, hi]`.
pub fn float(lo: f64, hi: f64) -> impl Parser<f64> {
    move |s: &str| {
        let v = finite(s)?;
        if v < lo || v > hi {
            return Err(format!("must be between {lo} and {hi}"));
        }
        Ok(v)
    }
}

/// A finite number in `(0, hi]`.
pub fn positive(hi: f64) -> impl Parser<f64> {
    move |s: &str| {
        let v = finite(s)?;
        if v <= 0.0 || v > hi {
            return Err(format!("must be greater than 0 and at most {hi}"));
        }
        Ok(v)
    }
}

/// A finite number in `[lo, hi)` (a probability below 1, say).
pub fn below(lo: f64, hi: f64) -> impl Parser<f64> {
    move |s: &str| {
        let v = finite(s)?;
        if v < lo || v >= hi {
            return Err(format!("must be at least {lo} and below {hi}"));
        }
        Ok(v)
    }
}

/// `i/n` with `0 <= i < n` (n at most a million) → (i, n).
pub fn shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("must look like i/n with 0 <= i < n, got '{s}'");
    let (a, b) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n || n > 1_000_000 {
        return Err(bad());
    }
    Ok((i, n))
}

/// The jobs of shard `i/n` (`--shard`, checked by [`shard`]): every n-th from the i-th; all of
/// them without a shard.
pub fn take_shard<T>(jobs: Vec<T>, s: Option<&str>) -> crate::Result<Vec<T>> {
    let Some(s) = s else { return Ok(jobs) };
    let (i, n) = shard(s).map_err(|e| crate::Error::usage(format!("--shard {e}")))?;
    Ok(jobs
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i)
        .map(|(_, j)| j)
        .collect())
}

/// [`shard`], kept as the text given (for option structs that parse it again later).
pub fn shard_text(s: &str) -> Result<String, String> {
    shard(s).map(|_| s.to_string())
}

/// An output folder (`-o` of a command that writes a folder): refused when it, or the first of
/// its parents that exists, is a file (or a FIFO, a device) rather than a folder.
pub fn output_folder(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if s.is_empty() {
        return Err("an empty path is no folder".into());
    }
    for (k, at) in p.ancestors().enumerate() {
        if at.as_os_str().is_empty() {
            break;
        }
        let Ok(m) = std::fs::metadata(at) else {
            continue;
        };
        if m.is_dir() {
            break;
        }
        let what = if m.is_file() {
            "a file"
        } else {
            "not a regular file (a FIFO, device or socket)"
        };
        return Err(if k == 0 {
            format!("exists and is {what}, not a folder")
        } else {
            format!("{} is {what}, not a folder", at.display())
        });
    }
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_what_lies_outside_and_every_non_finite_float() {
        let c = count(1, 10);
        assert_eq!(c("3"), Ok(3));
        assert!(c("0").is_err() && c("11").is_err() && c("-1").is_err() && c("x").is_err());
        assert!(c("99999999999999999999999").is_err());
        let z = zero_or(100, 1000);
        assert_eq!((z("0"), z("100")), (Ok(0), Ok(100)));
        assert!(z("1").is_err() && z("1001").is_err());
        let f = float(0.0, 1.0);
        assert_eq!(f("0.5"), Ok(0.5));
        for bad in ["NaN", "nan", "inf", "-inf", "1e400", "2", "-0.1", "x", ""] {
            assert!(f(bad).is_err(), "{bad}");
        }
        let p = positive(10.0);
        assert!(p("0").is_err() && p("1e-300").is_ok() && p("11").is_err());
        let b = below(0.0, 1.0);
        assert!(b("0").is_ok() && b("1").is_err());
        assert_eq!(int::<u32>(32, 4096)("384"), Ok(384));
    }

    #[test]
    fn shards_are_i_of_n() {
        assert_eq!(shard("1/3"), Ok((1, 3)));
        for bad in ["3/3", "0/0", "x", "1", "-1/3", "1/", "/2", "0/99999999999"] {
            assert!(shard(bad).is_err(), "{bad}");
        }
        assert_eq!(shard_text("0/2").as_deref(), Ok("0/2"));
    }

    #[test]
    fn an_output_folder_that_is_a_file_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("f");
        std::fs::write(&f, "x").unwrap();
        let f = f.to_str().unwrap();
        assert_eq!(
            output_folder(f).unwrap_err(),
            "exists and is a file, not a folder"
        );
        assert!(output_folder(&format!("{f}/sub"))
            .unwrap_err()
            .contains("is a file"));
        let new = d.path().join("new/sub");
        assert_eq!(output_folder(new.to_str().unwrap()), Ok(new.clone()));
        assert!(output_folder(d.path().to_str().unwrap()).is_ok());
    }
}
