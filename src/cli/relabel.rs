//! `facemorph relabel`: give a landmark file's points new ids in file order, e.g. to bring a tool's
//! own numbering to iBUG ids (`--ids 0-16,36-47,17-21,27-35,22-26,48-67` for menpo's james.ljson).

use crate::error::{Error, Result};
use crate::landmarks::{self, Landmark};
use std::path::Path;

/// "0-3,7,9-10" → ["0", "1", "2", "3", "7", "9", "10"]; other tokens are taken as names.
pub fn parse_ids(spec: &str) -> Result<Vec<String>> {
    let mut out = Vec::new();
    for tok in spec.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        match tok
            .split_once('-')
            .and_then(|(a, b)| Some((a.parse::<u64>().ok()?, b.parse::<u64>().ok()?)))
        {
            Some((a, b)) if a <= b => out.extend((a..=b).map(|i| i.to_string())),
            Some(_) => return Err(Error::msg(format!("--ids: range '{tok}' runs backwards"))),
            None => out.push(tok.to_string()),
        }
    }
    Ok(out)
}

pub fn run(input: &Path, output: &Path, ids: &str) -> Result<()> {
    let lms = landmarks::read(input)?;
    let ids = parse_ids(ids)?;
    if ids.len() != lms.len() {
        return Err(Error::file(
            input,
            format!("has {} landmarks but --ids lists {}", lms.len(), ids.len()),
        ));
    }
    let out: Vec<Landmark> = lms
        .into_iter()
        .zip(ids)
        .map(|(l, id)| Landmark { id, ..l })
        .collect();
    landmarks::write(output, &out)?;
    println!(
        "relabel: wrote {} landmarks to {}",
        out.len(),
        output.display()
    );
    Ok(())
}
