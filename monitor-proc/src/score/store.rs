//! What the scorer keeps of the ticks themselves, in bounded memory: a decimated copy of the
//! records for the plots of report.html ([`PlotStore`]), and `timeseries.csv` written row by row
//! as the run goes ([`Timeseries`]).

use super::TickRecord;
use shared_types::TICK_S;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Records kept for plots at most (≈ 2 minutes at full rate; a longer run keeps every 2nd, 4th,
/// … tick, evenly over the whole run).
pub const PLOT_RECORDS: usize = 131_072;

/// A decimated copy of the records: every tick while it fits, then every other one, and so on.
#[derive(Debug, Clone)]
pub struct PlotStore {
    records: Vec<TickRecord>,
    stride: u64,
    cap: usize,
}

impl PlotStore {
    /// At most `cap` records, allocated now (nothing grows on the per-tick path).
    pub fn new(cap: usize) -> Self {
        let cap = cap.max(2);
        Self {
            records: Vec::with_capacity(cap),
            stride: 1,
            cap,
        }
    }

    /// Keep `r` if it falls on the current stride; halve the resolution when full.
    pub fn push(&mut self, r: TickRecord) {
        if !r.tick.is_multiple_of(self.stride) {
            return;
        }
        if self.records.len() == self.cap {
            let stride = self.stride * 2;
            self.records.retain(|x| x.tick.is_multiple_of(stride));
            self.stride = stride;
            if !r.tick.is_multiple_of(self.stride) {
                return;
            }
        }
        self.records.push(r);
    }

    /// The records kept, in order.
    pub fn records(&self) -> &[TickRecord] {
        &self.records
    }

    /// Ticks between kept records.
    pub fn stride(&self) -> u64 {
        self.stride
    }
}

/// Header of `timeseries.csv` (SI units as named; `fdi_phase` 255 for a tick without a health
/// sample).
pub const CSV_HEADER: &str = "t_s,mode,x_m,y_m,z_m,x_ref_m,y_ref_m,z_ref_m,roll_rad,pitch_rad,yaw_rad,\
roll_ref_rad,pitch_ref_rad,yaw_ref_rad,res_roll_rad,res_pitch_rad,res_yaw_rad,thr_roll_rad,\
thr_pitch_rad,thr_yaw_rad,res_p_radps,res_q_radps,res_r_radps,thr_p_radps,thr_q_radps,\
thr_r_radps,w_est1,w_est2,w_est3,w_est4,gamma_est1,gamma_est2,gamma_est3,gamma_est4,w_true1,\
w_true2,w_true3,w_true4,rpm1,rpm2,rpm3,rpm4,throttle1,throttle2,throttle3,throttle4,fault_mask,\
fdi_phase,fault_kind,crashed";

/// One CSV row of `r` into `line` (cleared first).
pub fn csv_row(r: &TickRecord, line: &mut String) {
    line.clear();
    let _ = write!(line, "{:.3},{}", r.tick as f64 * TICK_S, r.mode);
    for v in r
        .pos
        .iter()
        .chain(&r.pos_ref)
        .chain(&r.att)
        .chain(&r.att_ref)
        .chain(&r.residual)
        .chain(&r.threshold)
        .chain(&r.residual_rate)
        .chain(&r.threshold_rate)
        .chain(&r.w_est)
        .chain(&r.gamma_est)
        .chain(&r.w_true)
        .chain(&r.rpm)
    {
        let _ = write!(line, ",{v}");
    }
    for t in r.throttle {
        let _ = write!(line, ",{t}");
    }
    let _ = writeln!(
        line,
        ",{},{},{},{}",
        r.mask.bits(),
        r.phase,
        r.kinds.bits(),
        u8::from(r.crashed)
    );
}

/// `timeseries.csv`, written as the run goes (1 MiB buffer). A write error stops the writing and
/// is kept for the report; the flight is never held up by the file.
pub struct Timeseries {
    path: PathBuf,
    out: Option<std::io::BufWriter<std::fs::File>>,
    line: String,
    error: Option<String>,
}

impl Timeseries {
    /// Create `path` and write the header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let file = std::fs::File::create(path)?;
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        writeln!(out, "{CSV_HEADER}")?;
        Ok(Self {
            path: path.to_path_buf(),
            out: Some(out),
            line: String::with_capacity(512),
            error: None,
        })
    }

    /// Append the row of `r`.
    pub fn push(&mut self, r: &TickRecord) {
        let Some(out) = self.out.as_mut() else {
            return;
        };
        csv_row(r, &mut self.line);
        if let Err(e) = out.write_all(self.line.as_bytes()) {
            self.fail(e);
        }
    }

    fn fail(&mut self, e: std::io::Error) {
        self.error = Some(format!("writing {}: {e}", self.path.display()));
        self.out = None;
    }

    /// Flush what is buffered; the first error met, if any.
    pub fn finish(&mut self) -> Option<String> {
        if let Some(mut out) = self.out.take()
            && let Err(e) = out.flush()
        {
            self.fail(e);
        }
        self.error.clone()
    }
}

impl std::fmt::Debug for Timeseries {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Timeseries")
            .field("path", &self.path)
            .field("error", &self.error)
            .finish()
    }
}
