//! `run.mcap`: the [`Encoder`]'s messages in the MCAP container, zstd-compressed chunks with
//! the file's own summary, index and statistics.

use super::{Channel, ENCODING, Encoder, SCHEMA_ENCODING, Sink};
use anyhow::{Context, Result};
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// File name in a run folder.
pub const FILE: &str = "run.mcap";

/// Messages per topic, as the file's own statistics count them.
pub type Counts = BTreeMap<String, u64>;

/// Writes run.mcap as the ticks are handed on.
pub type McapRecorder = Encoder<McapFile>;

/// The open file: its channel ids, the message sequence, the first error met.
pub struct McapFile {
    path: PathBuf,
    out: Option<Writer<BufWriter<std::fs::File>>>,
    ids: [u16; Channel::ALL.len()],
    sequence: u32,
    error: Option<String>,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile")
            .field("path", &self.path)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

impl McapRecorder {
    /// Create `path` for a vehicle sampled every `tick_s` seconds: schemas, channels and the
    /// static `world` → `ned` transform.
    pub fn create(path: &Path, tick_s: f64) -> Result<Self> {
        Ok(Encoder::new(McapFile::create(path)?, tick_s))
    }

    /// Close the file: its summary, index and statistics. Messages per topic, or the first
    /// error met.
    pub fn finish(&mut self) -> std::result::Result<Counts, String> {
        self.sink_mut().finish()
    }
}

impl McapFile {
    fn create(path: &Path) -> Result<Self> {
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        // zstd level 1 in the monitor's own thread: the default (level 3 on a pool of one worker
        // thread per core) took 4 s of CPU for a 60 s run and put threads beside the flight
        // processes.
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(concat!("quadfdi ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .with_context(|| format!("writing {}", path.display()))?;
        let ids = Self::channels(&mut w).with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            out: Some(w),
            ids,
            sequence: 0,
            error: None,
        })
    }

    fn channels(
        w: &mut Writer<BufWriter<std::fs::File>>,
    ) -> mcap::McapResult<[u16; Channel::ALL.len()]> {
        let none = BTreeMap::new();
        let mut ids = [0; Channel::ALL.len()];
        for ch in Channel::ALL {
            let schema = w.add_schema(ch.schema_name(), SCHEMA_ENCODING, ch.schema().as_bytes())?;
            ids[ch.index()] = w.add_channel(schema, ch.topic(), ENCODING, &none)?;
        }
        Ok(ids)
    }

    fn finish(&mut self) -> std::result::Result<Counts, String> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        let Some(mut w) = self.out.take() else {
            return Err(format!("{} already finished", self.path.display()));
        };
        let summary = w
            .finish()
            .map_err(|e| format!("finishing {}: {e}", self.path.display()))?;
        let stats = summary.stats.unwrap_or_default();
        Ok(summary
            .channels
            .values()
            .map(|c| {
                let n = stats.channel_message_counts.get(&c.id).copied();
                (c.topic.clone(), n.unwrap_or(0))
            })
            .collect())
    }
}

impl Sink for McapFile {
    fn write(&mut self, ch: Channel, log_time: u64, publish_time: u64, payload: &str) {
        let Some(w) = self.out.as_mut() else {
            return;
        };
        let header = MessageHeader {
            channel_id: self.ids[ch.index()],
            sequence: self.sequence,
            log_time,
            publish_time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        if let Err(e) = w.write_to_known_channel(&header, payload.as_bytes()) {
            self.error = Some(format!("writing {}: {e}", self.path.display()));
            self.out = None;
        }
    }
}
