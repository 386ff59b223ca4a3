//! The Crazyflie firmware's binary uSD-card log (the format of `tools/usdlog/cfusdlog.py` in
//! bitcraze's crazyflie-firmware, which CrazyPAD's raw `data/controller_data/*/E*_logNN` files
//! use), decoded so that `convert-crazypad` takes the public dataset as it is published.
//!
//! Layout, all little-endian: a `0xBC` byte; `u16` version (1 or 2) and `u16` number of event
//! types; per event type a `u16` id, its NUL-terminated name, a `u16` variable count and per
//! variable a NUL-terminated `name(t)` with `t` a Python `struct` code (`b B h H i I q Q f d`);
//! then records, each a `u16` event id and a timestamp (`u32` ms in version 1, `u64` µs in
//! version 2) followed by the event's variables packed without padding; last, the CRC-32 of
//! everything before it. A CRC that does not match is reported, as the firmware's tool does,
//! and the records are still read (several CrazyPAD logs have one); a record cut short by the
//! end of the file ends the log.

use anyhow::{Result, bail, ensure};

/// One event type's records: timestamps and each variable's values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Event {
    /// Event name (`fixedFrequency` for a periodic log).
    pub name: String,
    /// Variable names, in the record's order.
    pub variables: Vec<String>,
    /// Record timestamps, ms.
    pub t_ms: Vec<f64>,
    /// Per record, the variables' values.
    pub values: Vec<Vec<f64>>,
}

impl Event {
    /// Column of variable `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.variables.iter().position(|v| v == name)
    }
}

/// A decoded log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UsdLog {
    /// Every event type of the header, with its records.
    pub events: Vec<Event>,
    /// False when the file's CRC-32 does not match its contents.
    pub crc_ok: bool,
}

/// First byte of every uSD log.
pub const MAGIC: u8 = 0xBC;

/// Size in bytes of a `struct` code's value.
fn size_of(code: u8) -> Option<usize> {
    Some(match code {
        b'b' | b'B' | b'c' | b'?' => 1,
        b'h' | b'H' | b'e' => 2,
        b'i' | b'I' | b'l' | b'L' | b'f' => 4,
        b'q' | b'Q' | b'd' => 8,
        _ => return None,
    })
}

/// The value of a `struct` code from its bytes.
fn value(code: u8, b: &[u8]) -> f64 {
    let a = |n: usize| -> [u8; 8] {
        let mut x = [0u8; 8];
        x[..n].copy_from_slice(&b[..n]);
        x
    };
    match code {
        b'b' => f64::from(b[0] as i8),
        b'B' | b'c' | b'?' => f64::from(b[0]),
        b'h' => f64::from(i16::from_le_bytes([b[0], b[1]])),
        b'H' => f64::from(u16::from_le_bytes([b[0], b[1]])),
        b'i' | b'l' => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        b'I' | b'L' => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        b'f' => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        b'q' => i64::from_le_bytes(a(8)) as f64,
        b'Q' => u64::from_le_bytes(a(8)) as f64,
        b'd' => f64::from_le_bytes(a(8)),
        _ => f64::NAN,
    }
}

/// A cursor over the header's bytes; every read names what it wanted when the file ends.
struct Cursor<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        ensure!(
            self.at + n <= self.data.len(),
            "the header ends inside {what} (byte {})",
            self.at
        );
        let s = &self.data[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn u16(&mut self, what: &str) -> Result<u16> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn name(&mut self, what: &str) -> Result<String> {
        let rest = &self.data[self.at.min(self.data.len())..];
        let Some(end) = rest.iter().position(|&c| c == 0) else {
            bail!("the header ends inside {what} (byte {})", self.at);
        };
        let s = String::from_utf8_lossy(&rest[..end]).into_owned();
        self.at += end + 1;
        Ok(s)
    }
}

/// How one event type's records are laid out: its id, its variables' codes and their size.
struct Layout {
    id: u16,
    codes: Vec<u8>,
    bytes: usize,
}

/// True when `data` starts like a uSD log.
pub fn looks_like(data: &[u8]) -> bool {
    data.len() > 5 && data[0] == MAGIC
}

/// Decode a whole uSD log.
pub fn decode(data: &[u8]) -> Result<UsdLog> {
    let (body, version, mut c) = open(data)?;
    let (events, layouts) = header(&mut c)?;
    let mut crc = flate2::Crc::new();
    crc.update(body);
    let stored = u32::from_le_bytes(data[data.len() - 4..].try_into().unwrap_or([0; 4]));
    let mut log = UsdLog {
        events,
        crc_ok: crc.sum() == stored,
    };
    records(body, c.at, version, &layouts, &mut log.events)?;
    Ok(log)
}

/// The event types a uSD log's header declares, without their records (to tell what a file
/// holds before converting it).
pub fn declared_events(data: &[u8]) -> Result<Vec<Event>> {
    let (_, _, mut c) = open(data)?;
    Ok(header(&mut c)?.0)
}

/// The log's body (all but the CRC), its version, and a cursor past the version.
fn open(data: &[u8]) -> Result<(&[u8], u16, Cursor<'_>)> {
    ensure!(
        looks_like(data),
        "not a Crazyflie uSD log (no 0xBC first byte)"
    );
    ensure!(data.len() >= 9, "only {} bytes", data.len());
    let body = &data[..data.len() - 4];
    let mut c = Cursor { data: body, at: 1 };
    let version = c.u16("the version")?;
    ensure!(
        version == 1 || version == 2,
        "version {version} (only 1 and 2 are known)"
    );
    Ok((body, version, c))
}

/// The event types of the header.
fn header(c: &mut Cursor) -> Result<(Vec<Event>, Vec<Layout>)> {
    let n = c.u16("the number of event types")?;
    let (mut events, mut layouts) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let id = c.u16("an event id")?;
        let name = c.name("an event name")?;
        let vars = c.u16("a variable count")?;
        let mut ev = Event {
            name,
            ..Event::default()
        };
        let mut codes = Vec::new();
        for _ in 0..vars {
            let v = c.name("a variable name")?;
            let b = v.as_bytes();
            ensure!(
                b.len() >= 4 && b[b.len() - 1] == b')' && b[b.len() - 3] == b'(',
                "event '{}': variable '{v}' is not 'name(t)'",
                ev.name
            );
            let code = b[b.len() - 2];
            ensure!(
                size_of(code).is_some(),
                "event '{}': variable '{v}' has an unknown type '{}'",
                ev.name,
                code as char
            );
            codes.push(code);
            ev.variables.push(v[..v.len() - 3].to_string());
        }
        let bytes = codes.iter().filter_map(|&k| size_of(k)).sum();
        layouts.push(Layout { id, codes, bytes });
        events.push(ev);
    }
    Ok((events, layouts))
}

/// Every record from byte `at` of `body` into its event.
fn records(
    body: &[u8],
    mut at: usize,
    version: u16,
    layouts: &[Layout],
    events: &mut [Event],
) -> Result<()> {
    let stamp = if version == 1 { 4 } else { 8 };
    while at + 2 + stamp <= body.len() {
        let id = u16::from_le_bytes([body[at], body[at + 1]]);
        let s = &body[at + 2..at + 2 + stamp];
        let t_ms = if version == 1 {
            f64::from(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        } else {
            u64::from_le_bytes(s.try_into().unwrap_or([0; 8])) as f64 / 1000.0
        };
        at += 2 + stamp;
        let Some(k) = layouts.iter().position(|l| l.id == id) else {
            bail!("byte {at}: a record of event id {id}, which the header does not declare");
        };
        let l = &layouts[k];
        if at + l.bytes > body.len() {
            break;
        }
        let mut row = Vec::with_capacity(l.codes.len());
        let mut p = at;
        for &code in &l.codes {
            let n = size_of(code).unwrap_or(0);
            row.push(value(code, &body[p..p + n]));
            p += n;
        }
        at += l.bytes;
        events[k].t_ms.push(t_ms);
        events[k].values.push(row);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A version-2 log of one event `fixedFrequency` with `a(f)` and `b(h)`, records `rows`.
    fn log(rows: &[(u64, f32, i16)]) -> Vec<u8> {
        let mut d = vec![MAGIC];
        d.extend(2u16.to_le_bytes());
        d.extend(1u16.to_le_bytes());
        d.extend(7u16.to_le_bytes());
        d.extend(b"fixedFrequency\0");
        d.extend(2u16.to_le_bytes());
        d.extend(b"a(f)\0b(h)\0");
        for &(t_us, a, b) in rows {
            d.extend(7u16.to_le_bytes());
            d.extend(t_us.to_le_bytes());
            d.extend(a.to_le_bytes());
            d.extend(b.to_le_bytes());
        }
        let mut crc = flate2::Crc::new();
        crc.update(&d);
        d.extend(crc.sum().to_le_bytes());
        d
    }

    #[test]
    fn records_decode_into_their_event_with_times_in_ms() {
        let l = decode(&log(&[(1_000, 1.5, -3), (11_000, 2.5, 7)])).unwrap();
        assert!(l.crc_ok);
        let e = &l.events[0];
        assert_eq!(
            (e.name.as_str(), e.variables.clone()),
            ("fixedFrequency", vec!["a".to_string(), "b".to_string()])
        );
        assert_eq!(e.t_ms, vec![1.0, 11.0]);
        assert_eq!(e.values, vec![vec![1.5, -3.0], vec![2.5, 7.0]]);
        assert_eq!(e.column("b"), Some(1));
    }

    #[test]
    fn a_bad_crc_is_reported_and_a_broken_header_is_an_error() {
        let mut d = log(&[(1_000, 1.0, 1)]);
        let n = d.len();
        d[n - 1] ^= 0xFF;
        assert!(!decode(&d).unwrap().crc_ok);
        assert!(
            decode(&d[..12])
                .unwrap_err()
                .to_string()
                .contains("header ends")
        );
        let mut v = log(&[]);
        v[1] = 9;
        assert!(decode(&v).unwrap_err().to_string().contains("version 9"));
        assert!(decode(b"hello, world").is_err());
    }
}
