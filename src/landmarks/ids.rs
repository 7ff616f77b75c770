//! Landmark ids written as ranges ("0-16,36-47,…"), and giving a file's points new ids in file order
//! (e.g. menpo's label-grouped 68 points back to iBUG ids).

use super::Landmark;
use crate::error::{Error, Result};

/// "0-3,7,9-10" → ["0", "1", "2", "3", "7", "9", "10"]; other tokens are taken as names. A spec
/// that would expand to more than `limit` ids is refused before anything is allocated, so a typo
/// such as `0-99999999999` is an error, not an out-of-memory abort.
pub fn parse_ids(spec: &str, limit: usize) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut count: u64 = 0;
    for tok in spec.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        let range = tok
            .split_once('-')
            .and_then(|(a, b)| Some((a.parse::<u64>().ok()?, b.parse::<u64>().ok()?)));
        let n = match range {
            Some((a, b)) if a <= b => (b - a).saturating_add(1),
            Some(_) => return Err(Error::msg(format!("range '{tok}' runs backwards"))),
            None => 1,
        };
        count = count.saturating_add(n);
        if count > limit as u64 {
            return Err(Error::msg(format!(
                "'{spec}' names more than {limit} ids (at '{tok}')"
            )));
        }
        match range {
            Some((a, b)) => out.extend((a..=b).map(|i| i.to_string())),
            None => out.push(tok.to_string()),
        }
    }
    Ok(out)
}

/// The same points with the ids of `spec`, in file order; the spec must name exactly one id per
/// landmark.
/// `input`'s landmarks relabelled by `spec`, written to `output` (refused where it is the input);
/// returns how many.
pub fn relabel_file(
    input: &std::path::Path,
    spec: &str,
    output: &std::path::Path,
) -> Result<usize> {
    crate::output::guard::apart(&[("OUTPUT", output)], &[("INPUT", input)])?;
    let out = relabel(super::read(input)?, spec).map_err(|e| e.in_file(input))?;
    crate::output::write_atomic(output, |t| super::write(t, &out))?;
    Ok(out.len())
}

pub fn relabel(lms: Vec<Landmark>, spec: &str) -> Result<Vec<Landmark>> {
    let ids = parse_ids(spec, lms.len())?;
    if ids.len() != lms.len() {
        return Err(Error::msg(format!(
            "has {} landmarks but the ids list {}",
            lms.len(),
            ids.len()
        )));
    }
    let mut seen = std::collections::HashSet::new();
    if let Some(twice) = ids.iter().find(|id| !seen.insert(id.as_str())) {
        return Err(Error::msg(format!(
            "--ids names '{twice}' more than once; each landmark needs its own id"
        )));
    }
    Ok(lms
        .into_iter()
        .zip(ids)
        .map(|(l, id)| Landmark { id, ..l })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_expand_and_huge_ones_are_refused() {
        assert_eq!(parse_ids("0-2,x,5", 10).unwrap(), ["0", "1", "2", "x", "5"]);
        assert!(parse_ids("3-1", 10).is_err());
        assert!(parse_ids("0-99999999999", 68).is_err());
        assert!(parse_ids("0-18446744073709551615", 68).is_err());
        assert!(parse_ids("0-67", 68).is_ok());
        assert!(parse_ids("0-68", 68).is_err());
    }
}
