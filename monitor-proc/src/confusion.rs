//! What a folder of replayed flights should have shown, and the confusion matrix of what replay
//! made of them (docs/LOG.md, "Labelled folders").
//!
//! A folder may carry `truth.csv` beside its logs: one line per log, `log,truth`, the log's path
//! relative to the folder and what it holds (`healthy`, `damage 4`, `damage 2+3`, `load 1+4`).
//! `convert-crazypad` writes it from CrazyPAD's class names. `replay` over the folder then
//! counts each log's verdict against its truth and writes `confusion.txt` / `confusion.json`.
//!
//! A verdict agrees with its truth when the class is the same and, for damage, the motors are
//! the same; a load agrees in class alone (where the FDI believes the load sits is in each
//! log's verdict, not in the matrix).

use crate::replay::Verdict;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// File name of a folder's labels.
pub const TRUTH_FILE: &str = "truth.csv";

/// What a flight holds, or what replay made of it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Label {
    /// Nothing wrong.
    Healthy,
    /// These motors (1–4, sorted) damaged.
    Damage(Vec<u8>),
    /// A load off the centre, towards these motors (1–4, sorted; empty when not said).
    Load(Vec<u8>),
}

impl Label {
    /// Parse `healthy`, `damage 2+3` or `load 4`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut words = text.split_whitespace();
        let class = words.next().unwrap_or("");
        let motors = match words.next() {
            None => Vec::new(),
            Some(m) => motors(m)?,
        };
        if words.next().is_some() {
            return Err(format!("'{text}': more than a class and its motors"));
        }
        match class {
            "healthy" if motors.is_empty() => Ok(Self::Healthy),
            "healthy" => Err(format!("'{text}': a healthy flight names no motor")),
            "damage" if motors.is_empty() => Err(format!("'{text}': damage names its motors")),
            "damage" => Ok(Self::Damage(motors)),
            "load" => Ok(Self::Load(motors)),
            _ => Err(format!(
                "'{text}': the class is healthy, damage or load, not '{class}'"
            )),
        }
    }

    /// The label of a replay verdict.
    pub fn of(v: &Verdict) -> Self {
        let mut m = v.motors.clone();
        m.sort_unstable();
        match v.class.as_str() {
            "damage" => Self::Damage(m),
            "load" => Self::Load(m),
            _ => Self::Healthy,
        }
    }

    /// The matrix's key: the class, with the motors for damage.
    fn key(&self) -> Self {
        match self {
            Self::Load(_) => Self::Load(Vec::new()),
            other => other.clone(),
        }
    }

    /// `healthy`, `damage 2+3`, `load 4`.
    pub fn text(&self) -> String {
        let join = |m: &[u8]| m.iter().map(u8::to_string).collect::<Vec<_>>().join("+");
        match self {
            Self::Healthy => "healthy".into(),
            Self::Damage(m) => format!("damage {}", join(m)),
            Self::Load(m) if m.is_empty() => "load".into(),
            Self::Load(m) => format!("load {}", join(m)),
        }
    }
}

/// Motors `2+3` → `[2, 3]`, each 1–4, sorted.
fn motors(text: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    for m in text.split('+') {
        match m.parse::<u8>() {
            Ok(k @ 1..=4) if !out.contains(&k) => out.push(k),
            _ => return Err(format!("'{text}': motors are 1–4 joined by '+'")),
        }
    }
    out.sort_unstable();
    Ok(out)
}

/// The labels of a folder: `truth.csv` in it, keyed by each log's path below the folder;
/// `None` when there is no such file.
pub fn read_truth(folder: &Path) -> Result<Option<BTreeMap<PathBuf, Label>>> {
    let path = folder.join(TRUTH_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let Some((log, truth)) = line.split_once(',') else {
            bail!("{}:{n}: expected 'log,truth'", path.display());
        };
        let label = Label::parse(truth.trim())
            .map_err(|e| anyhow::anyhow!("{}:{n}: {e}", path.display()))?;
        if out.insert(PathBuf::from(log.trim()), label).is_some() {
            bail!("{}:{n}: '{}' is labelled twice", path.display(), log.trim());
        }
    }
    Ok(Some(out))
}

/// `truth.csv` of `labels` (log path below the folder, label), in the order given.
pub fn truth_csv(labels: &[(PathBuf, Label)]) -> String {
    let mut s = String::from("log,truth\n");
    for (log, l) in labels {
        s += &format!("{},{}\n", log.display(), l.text());
    }
    s
}

/// How many flights of each truth got each verdict.
#[derive(Debug, Clone, Default)]
pub struct Confusion {
    /// Replayed logs without a label (not counted).
    pub unlabelled: usize,
    /// Flights per (truth, verdict), each by its matrix key ([`Label::key`]).
    cells: BTreeMap<(Label, Label), usize>,
}

impl Confusion {
    /// Count one flight.
    pub fn add(&mut self, truth: &Label, verdict: &Label) {
        *self.cells.entry((truth.key(), verdict.key())).or_default() += 1;
    }

    /// Flights counted.
    pub fn flights(&self) -> usize {
        self.cells.values().sum()
    }

    /// Flights whose verdict agrees with their truth.
    pub fn agree(&self) -> usize {
        self.cells
            .iter()
            .filter(|((t, v), _)| t == v)
            .map(|(_, n)| n)
            .sum()
    }

    /// Flights of truth `t` given verdict `v` (loads in class alone).
    pub fn count(&self, t: &Label, v: &Label) -> usize {
        self.cells.get(&(t.key(), v.key())).copied().unwrap_or(0)
    }

    /// Per truth (`healthy`, `damage 4`, `load`), the count per verdict.
    pub fn rows(&self) -> BTreeMap<String, BTreeMap<String, usize>> {
        let mut rows: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
        for ((t, v), n) in &self.cells {
            rows.entry(t.text()).or_default().insert(v.text(), *n);
        }
        rows
    }

    /// The matrix as a table: a row per truth, a column per verdict seen.
    pub fn table(&self) -> String {
        let truths: Vec<&Label> = dedup(self.cells.keys().map(|(t, _)| t));
        let verdicts: Vec<&Label> = dedup(self.cells.keys().map(|(_, v)| v));
        let width = verdicts
            .iter()
            .map(|v| v.text().len())
            .max()
            .unwrap_or(0)
            .max(5);
        let mut s = format!("{:<15}", "truth \\ verdict");
        for v in &verdicts {
            s += &format!(" {:>width$}", v.text());
        }
        s += &format!(" {:>7}\n", "flights");
        for t in &truths {
            s += &format!("{:<15}", t.text());
            let mut n = 0;
            for v in &verdicts {
                let c = self.count(t, v);
                n += c;
                s += &format!(
                    " {:>width$}",
                    if c == 0 { ".".into() } else { c.to_string() }
                );
            }
            s += &format!(" {n:>7}\n");
        }
        s += &format!(
            "{} of {} flights agree with their truth",
            self.agree(),
            self.flights()
        );
        if self.unlabelled > 0 {
            s += &format!(" ({} logs had no label)", self.unlabelled);
        }
        s.push('\n');
        s
    }
}

/// confusion.json: `flights`, `agree`, `unlabelled` and `rows` (per truth, the count per verdict).
impl Serialize for Confusion {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Json {
            flights: usize,
            agree: usize,
            unlabelled: usize,
            rows: BTreeMap<String, BTreeMap<String, usize>>,
        }
        Json {
            flights: self.flights(),
            agree: self.agree(),
            unlabelled: self.unlabelled,
            rows: self.rows(),
        }
        .serialize(ser)
    }
}

fn dedup<'a>(it: impl Iterator<Item = &'a Label>) -> Vec<&'a Label> {
    let mut v: Vec<&Label> = it.collect();
    v.sort();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_parse_and_print_back() {
        for t in ["healthy", "damage 4", "damage 2+3", "load 1+4", "load"] {
            assert_eq!(Label::parse(t).unwrap().text(), t);
        }
        assert_eq!(
            Label::parse("damage 3+2").unwrap(),
            Label::Damage(vec![2, 3])
        );
        for bad in [
            "",
            "broken 2",
            "damage",
            "damage 5",
            "damage 2+2",
            "healthy 1",
        ] {
            assert!(Label::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn damage_agrees_on_its_motors_and_a_load_in_class_alone() {
        let mut c = Confusion::default();
        let l = |t: &str| Label::parse(t).unwrap();
        c.add(&l("damage 4"), &l("damage 4"));
        c.add(&l("damage 4"), &l("damage 1"));
        c.add(&l("damage 2+3"), &l("damage 2"));
        c.add(&l("load 4"), &l("load 1+4"));
        c.add(&l("load 4"), &l("damage 4"));
        c.add(&l("healthy"), &l("load 1"));
        assert_eq!((c.flights(), c.agree()), (6, 2));
        assert_eq!(c.count(&l("load"), &l("load")), 1);
        assert_eq!(c.count(&l("load 4"), &l("damage 4")), 1);
        assert_eq!(c.rows()["damage 2+3"]["damage 2"], 1);
        let t = c.table();
        assert!(t.contains("2 of 6 flights agree"), "{t}");
        assert_eq!(t.lines().count(), 6, "{t}");
    }

    #[test]
    fn a_bad_truth_file_names_its_line() {
        let dir = std::env::temp_dir().join(format!("quadfdi-truth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(TRUTH_FILE),
            "log,truth\na.csv,healthy\nb.csv,damage 7\n",
        )
        .unwrap();
        let e = read_truth(&dir).unwrap_err().to_string();
        assert!(e.contains("truth.csv:3") && e.contains("1–4"), "{e}");
        std::fs::write(
            dir.join(TRUTH_FILE),
            truth_csv(&[("a.csv".into(), Label::Healthy)]),
        )
        .unwrap();
        let t = read_truth(&dir).unwrap().unwrap();
        assert_eq!(t[Path::new("a.csv")], Label::Healthy);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(read_truth(&dir).unwrap().is_none());
    }
}
