//! A study split across machines: `montecarlo --shard INDEX/OF` flies one part, `merge` puts the
//! parts back together into the summary one machine would have written (docs/ARCHITECTURE.md
//! §5). Flight i of a study is drawn from (master seed, i) alone, so where it flies changes
//! nothing about it.

use super::{DrawConfig, Verdict, draw, write_results};
use anyhow::{Context, Result, bail, ensure};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a study folder says about itself (`study.json`).
pub const STUDY_FILE: &str = "study.json";

/// One part of a study split across machines (`--shard INDEX/OF`): the flights whose index is
/// `index` modulo `of`, so every shard gets the same mix of flights and the shards together
/// fly each flight of the study once. [`merge`] puts their results back together.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, 0 ≤ index < of.
    pub index: u64,
    /// Shards in all.
    pub of: u64,
}

impl Shard {
    /// The whole study on one machine.
    pub const WHOLE: Self = Self { index: 0, of: 1 };

    /// Parse `INDEX/OF` (0-based, as Slurm's `$SLURM_ARRAY_TASK_ID` counts).
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("--shard {text}: expected INDEX/OF with 0 <= INDEX < OF, e.g. 0/4");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, of) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if of == 0 || index >= of {
            return Err(bad());
        }
        Ok(Self { index, of })
    }

    /// The indices of this shard among flights `0..n`, in order.
    pub fn flights(self, n: u64) -> impl Iterator<Item = u64> {
        (self.index..n).step_by(self.of as usize)
    }

    /// How many of flights `0..n` are this shard's.
    pub fn len(self, n: u64) -> u64 {
        n.saturating_sub(self.index).div_ceil(self.of)
    }

    /// No flight of `0..n` is this shard's.
    pub fn is_empty(self, n: u64) -> bool {
        self.len(n) == 0
    }
}

/// A study or one shard of it, as `study.json` records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyInfo {
    /// Master seed.
    pub master_seed: u64,
    /// Flights in the whole study.
    pub flights: u64,
    /// The part flown here ([`Shard::WHOLE`] for a whole study or a merge).
    pub shard: Shard,
    /// What the study draws.
    pub draw: DrawConfig,
    /// Wall time, s (of a merge: the shards' sum).
    pub wall_s: f64,
    /// Threads (of a merge: the shards' sum).
    pub threads: usize,
}

impl StudyInfo {
    /// Simulated flight time of this shard's flights, h (summed in index order).
    pub fn flight_hours(&self) -> f64 {
        self.shard
            .flights(self.flights)
            .map(|i| draw(self.master_seed, i, &self.draw).scenario.duration_s)
            .sum::<f64>()
            / 3600.0
    }

    fn read(dir: &Path) -> Result<(Self, Vec<Verdict>)> {
        let read = |name: &str| {
            let p = dir.join(name);
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))
        };
        let info: Self = serde_json::from_str(&read(STUDY_FILE)?)
            .with_context(|| format!("{}: not a study.json", dir.join(STUDY_FILE).display()))?;
        let verdicts: Vec<Verdict> =
            serde_json::from_str(&read("flights.json")?).with_context(|| {
                format!("{}: not a flights.json", dir.join("flights.json").display())
            })?;
        Ok((info, verdicts))
    }

    /// The flights of `verdicts` are exactly this shard's.
    fn check_complete(&self, dir: &Path, verdicts: &[Verdict]) -> Result<()> {
        let want: Vec<u64> = self.shard.flights(self.flights).collect();
        let got: Vec<u64> = verdicts.iter().map(|v| v.index).collect();
        ensure!(
            want == got,
            "{}: shard {}/{} should hold flights {}..{} step {} ({} flights), flights.json holds {} (an unfinished or edited shard)",
            dir.display(),
            self.shard.index,
            self.shard.of,
            self.shard.index,
            self.flights,
            self.shard.of,
            want.len(),
            got.len()
        );
        Ok(())
    }
}

/// A shard folder as read: where, what it says it is, its verdicts.
type Part = (PathBuf, StudyInfo, Vec<Verdict>);

/// Merge the shard folders `dirs` of one study into `out`: the same summary.txt, summary.json
/// and flights.json one machine would write for it (but for the wall time and thread count,
/// which are the shards' sums), and every failing flight's scenario file. Refuses shards of
/// different studies, a shard missing or given twice, and a shard that did not finish.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<bool> {
    ensure!(!dirs.is_empty(), "merge: no shard folders given");
    let mut parts: Vec<Part> = Vec::with_capacity(dirs.len());
    for d in dirs {
        let (info, verdicts) = StudyInfo::read(d)?;
        info.check_complete(d, &verdicts)?;
        parts.push((d.clone(), info, verdicts));
    }
    check_set(&parts)?;
    std::fs::create_dir_all(out.join("failures"))
        .with_context(|| format!("creating {}", out.display()))?;
    let first = &parts[0].1;
    let mut verdicts: Vec<Verdict> = Vec::with_capacity(first.flights as usize);
    for (d, _, v) in &parts {
        copy_failures(&d.join("failures"), &out.join("failures"))?;
        verdicts.extend(v.iter().cloned());
    }
    verdicts.sort_by_key(|v| v.index);
    let info = StudyInfo {
        shard: Shard::WHOLE,
        wall_s: parts.iter().map(|p| p.1.wall_s).sum(),
        threads: parts.iter().map(|p| p.1.threads).sum(),
        ..first.clone()
    };
    write_results(out, &info, &verdicts)
}

/// The parts are the shards of one study, each once, none missing.
fn check_set(parts: &[Part]) -> Result<()> {
    let (first_dir, first) = (&parts[0].0, &parts[0].1);
    let of = first.shard.of;
    let mut seen: Vec<Option<&PathBuf>> = vec![None; of as usize];
    for (d, info, _) in parts {
        let same = info.master_seed == first.master_seed
            && info.flights == first.flights
            && info.draw == first.draw
            && info.shard.of == of;
        if !same {
            bail!(
                "{}: shard of another study (master seed {}, {} flights, {} shards) than {} (master seed {}, {} flights, {} shards)",
                d.display(),
                info.master_seed,
                info.flights,
                info.shard.of,
                first_dir.display(),
                first.master_seed,
                first.flights,
                of
            );
        }
        let Some(slot) = seen.get_mut(info.shard.index as usize) else {
            bail!(
                "{}: shard {}/{of} is not a shard of {of}",
                d.display(),
                info.shard.index
            );
        };
        if let Some(other) = slot.replace(d) {
            bail!(
                "shard {}/{of} given twice: {} and {}",
                info.shard.index,
                other.display(),
                d.display()
            );
        }
    }
    let missing: Vec<String> = (0..of)
        .filter(|&i| seen[i as usize].is_none())
        .map(|i| format!("{i}/{of}"))
        .collect();
    ensure!(
        missing.is_empty(),
        "merge: shard(s) {} missing",
        missing.join(", ")
    );
    Ok(())
}

/// Copy the scenario files of `from` (if it exists) into `to`.
fn copy_failures(from: &Path, to: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(from) else {
        return Ok(());
    };
    for e in entries {
        let p = e
            .with_context(|| format!("reading {}", from.display()))?
            .path();
        if p.extension().is_some_and(|x| x == "toml") {
            let dest = to.join(p.file_name().unwrap_or_default());
            std::fs::copy(&p, &dest)
                .with_context(|| format!("copying {} to {}", p.display(), dest.display()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_split_a_study_into_disjoint_parts() {
        assert_eq!(Shard::parse("1/4"), Ok(Shard { index: 1, of: 4 }));
        for bad in ["4/4", "1/0", "x/2", "3", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        let n = 11;
        let mut all: Vec<u64> = (0..3)
            .flat_map(|i| Shard { index: i, of: 3 }.flights(n))
            .collect();
        assert_eq!(Shard { index: 2, of: 3 }.len(n), 3);
        assert_eq!(Shard { index: 0, of: 3 }.len(n), 4);
        assert!(Shard { index: 5, of: 8 }.is_empty(3));
        all.sort_unstable();
        assert_eq!(all, (0..n).collect::<Vec<_>>());
        assert_eq!(Shard::WHOLE.flights(n).count() as u64, n);
    }
}
