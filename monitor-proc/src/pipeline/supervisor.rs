//! The three flight processes of a multi-process run: started next to the monitor's own binary,
//! watched while they fly, stopped at the end, and described in the report.

use super::LaunchOptions;
use crate::report::ProcessReport;
use anyhow::{Context, Result, bail};
use shared_types::rt::now_ns;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};

/// A flight process's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// plant-proc: the vehicle and the clock.
    Plant,
    /// controller-proc.
    Controller,
    /// fdi-proc.
    Fdi,
}

impl Role {
    /// In start order: the plant last, so that it finds its peers (it waits for them anyway).
    pub const START_ORDER: [Role; 3] = [Self::Controller, Self::Fdi, Self::Plant];

    /// The binary's name.
    pub const fn binary(self) -> &'static str {
        match self {
            Self::Plant => "plant-proc",
            Self::Controller => "controller-proc",
            Self::Fdi => "fdi-proc",
        }
    }

    /// The name its stats file carries (`<name>.stats.json`).
    pub const fn stats_name(self) -> &'static str {
        match self {
            Self::Plant => "plant",
            Self::Controller => "controller",
            Self::Fdi => "fdi",
        }
    }

    /// Whether the flight can go on without this process (the vehicle never depends on the FDI:
    /// the controller falls back to nominal allocation).
    pub const fn flight_needs_it(self) -> bool {
        !matches!(self, Self::Fdi)
    }
}

/// One launched process.
struct Proc {
    role: Role,
    child: Child,
    exited: Option<ExitStatus>,
    ended_at_s: Option<f64>,
    rss_start_kb: u64,
    rss_end_kb: u64,
}

/// Something a process did since the last look.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exit {
    /// Which process.
    pub role: Role,
    /// How it ended, in words (`exit code 1`, `killed by signal 6`).
    pub how: String,
    /// It ended with exit code 0. Whether that was well depends on whether the run was over
    /// by then, which the caller judges once it has read what the process sent before it left.
    pub success: bool,
}

impl Exit {
    /// It ended well: exit code 0 after the run's end (or after it was asked to stop).
    pub fn clean(&self, run_over: bool) -> bool {
        self.success && run_over
    }
}

/// The flight processes of one run.
pub struct Supervisor {
    procs: Vec<Proc>,
}

/// Resident set size of `pid`, kB (0 if unreadable).
pub fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// A sibling binary of the running one.
pub fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating monitor-proc")?;
    let p = exe.with_file_name(name);
    if !p.exists() {
        bail!(
            "{} not found next to {} (build the workspace: cargo build --release --bins)",
            p.display(),
            exe.display()
        );
    }
    Ok(p)
}

/// An exit status in words.
pub fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

impl Supervisor {
    /// Start the three flight processes for `scenario_file` with `o`'s flags; plant-proc gets
    /// `plant_extra` too.
    pub fn start(scenario_file: &Path, o: &LaunchOptions, plant_extra: &[&str]) -> Result<Self> {
        let mut procs = Vec::with_capacity(Role::START_ORDER.len());
        for role in Role::START_ORDER {
            let mut c = Command::new(sibling(role.binary())?);
            c.arg("--scenario").arg(scenario_file).args([
                "--domain",
                &o.domain,
                "--mode",
                o.mode.name(),
            ]);
            match role {
                Role::Fdi => c.args(["--wake", &o.wake.fdi.to_arg()]),
                Role::Controller => c.args(["--wake", &o.wake.controller.to_arg()]),
                Role::Plant => &mut c,
            };
            c.arg("--out").arg(&o.out);
            if o.rt {
                c.arg("--rt");
            }
            if role == Role::Plant {
                c.args(plant_extra);
            }
            let child = c
                .spawn()
                .with_context(|| format!("starting {}", role.binary()))?;
            procs.push(Proc {
                role,
                child,
                exited: None,
                ended_at_s: None,
                rss_start_kb: 0,
                rss_end_kb: 0,
            });
        }
        Ok(Self { procs })
    }

    /// True while the process of `role` runs.
    pub fn alive(&self, role: Role) -> bool {
        self.procs
            .iter()
            .any(|p| p.role == role && p.exited.is_none())
    }

    /// True once every process has ended.
    pub fn all_exited(&self) -> bool {
        self.procs.iter().all(|p| p.exited.is_some())
    }

    /// True when the process of `role` ended with exit code 0.
    pub fn succeeded(&self, role: Role) -> bool {
        self.procs
            .iter()
            .any(|p| p.role == role && p.exited.is_some_and(|s| s.success()))
    }

    /// Look at every process: sample resident memory (the first reading once `flying`, the last
    /// while alive) and collect those that ended since the last look. `t_s` is the simulated time
    /// reached.
    pub fn poll(&mut self, flying: bool, t_s: f64) -> Vec<Exit> {
        let mut exits = Vec::new();
        for p in self.procs.iter_mut().filter(|p| p.exited.is_none()) {
            let rss = rss_kb(p.child.id());
            if flying && p.rss_start_kb == 0 {
                p.rss_start_kb = rss;
            }
            if rss > 0 {
                p.rss_end_kb = rss;
            }
            if let Ok(Some(st)) = p.child.try_wait() {
                p.exited = Some(st);
                p.ended_at_s = Some(t_s);
                exits.push(Exit {
                    role: p.role,
                    how: describe(&st),
                    success: st.success(),
                });
            }
        }
        exits
    }

    /// Ask every running process to stop (SIGTERM).
    pub fn terminate(&self) {
        use nix::sys::signal::{Signal, kill};
        use nix::unistd::Pid;
        for p in self.procs.iter().filter(|p| p.exited.is_none()) {
            kill(Pid::from_raw(p.child.id() as i32), Signal::SIGTERM).ok();
        }
    }

    /// Wait up to `ms` for every process to end; true if they all did.
    pub fn wait_all(&mut self, ms: u64) -> bool {
        let until = now_ns() + ms * 1_000_000;
        while now_ns() < until {
            for p in self.procs.iter_mut().filter(|p| p.exited.is_none()) {
                if let Ok(Some(st)) = p.child.try_wait() {
                    p.exited = Some(st);
                }
            }
            if self.all_exited() {
                return true;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        false
    }

    /// Kill whatever still runs; returns the roles killed.
    pub fn kill_remaining(&mut self) -> Vec<Role> {
        let mut killed = Vec::new();
        for p in self.procs.iter_mut().filter(|p| p.exited.is_none()) {
            p.child.kill().ok();
            p.exited = p.child.wait().ok();
            killed.push(p.role);
        }
        killed
    }

    /// The processes as report.json lists them, with what each counted about its inputs (the
    /// stats it wrote to `dir` at exit).
    pub fn report(&self, dir: &Path) -> Vec<ProcessReport> {
        self.procs
            .iter()
            .map(|p| ProcessReport {
                name: p.role.binary().to_string(),
                pid: p.child.id(),
                exit: p.exited.as_ref().map_or("running".into(), describe),
                ended_at_s: p.ended_at_s,
                rss_start_kb: p.rss_start_kb,
                rss_end_kb: p.rss_end_kb,
                stats: shared_types::feed::ProcessStats::read(dir, p.role.stats_name()),
            })
            .collect()
    }
}
