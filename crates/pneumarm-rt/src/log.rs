//! The crash-safe telemetry log: MCAP (the format Foxglove, PlotJuggler and rosbag2 read),
//! written by a thread of its own so file I/O never delays the cycle.
//!
//! Topics, JSON messages (`message_encoding` "json", a JSON Schema each):
//! - `/pneumarm/cycle`: one message per cycle, per-joint arrays named as the simulation's
//!   columns (`reference`, `measured`, `command`, `voltage_left`, `proxy`, ...), each
//!   joint's supervisor mode and the pressures it sent, each motor's measured armature
//!   `current` (A, the mean over the previous period: cycle k's is period k-1's; null without
//!   a current sensor), the runtime's mode,
//!   the period error and computation time, and the link counters;
//! - `/pneumarm/event`: state changes (running, safe stop and its reason, completion).
//!
//! Log times are `CLOCK_MONOTONIC` ns of the cycle's wake-up.
//!
//! Chunks are closed and the file flushed every [`FLUSH_CYCLES`] cycles, so a SIGKILL loses
//! at most that much (50 ms at 1 kHz) and what is on disk is a readable MCAP without its
//! summary (readers stream it: `pneumarm.runlog.read`).

use crate::rt::{LogItem, Mode, Record};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;

/// Cycles between chunk closes and flushes.
pub const FLUSH_CYCLES: u64 = 50;
/// Records the channel holds before the cycle starts dropping them (counted).
pub const CHANNEL_CAPACITY: usize = 8192;

const CYCLE_SCHEMA: &str = r#"{"title":"pneumarm cycle","type":"object","properties":{"k":{"type":"integer"},"t":{"type":"number","description":"s since the first deadline"},"mode":{"type":"string"},"fresh":{"type":"boolean"},"reference":{"type":"array","description":"rad"},"reference_velocity":{"type":"array"},"reference_acceleration":{"type":"array"},"measured":{"type":"array","description":"rad"},"pressure_left":{"type":"array","description":"Pa"},"pressure_right":{"type":"array"},"current":{"type":"array","description":"A, mean over the previous period"},"command":{"type":"array","description":"Pa (dP) or V, after the supervisor"},"pressure_command_left":{"type":"array","description":"Pa the supervisor sent (V for a motor)"},"pressure_command_right":{"type":"array"},"supervisor":{"type":"array","description":"each joint's supervisor mode"},"voltage_left":{"type":"array","description":"V"},"voltage_right":{"type":"array"},"proxy":{"type":"array"},"disturbance":{"type":"array"},"velocity_estimate":{"type":"array"},"sliding":{"type":"array"},"coupling":{"type":"array"},"wake_error_ns":{"type":"integer"},"compute_ns":{"type":"integer"},"link":{"type":"object"}}}"#;
const EVENT_SCHEMA: &str = r#"{"title":"pneumarm event","type":"object","properties":{"k":{"type":"integer"},"t":{"type":"number"},"text":{"type":"string"}}}"#;

#[derive(Serialize)]
struct CycleMsg<'a> {
    k: u64,
    t: f64,
    mode: Mode,
    fresh: bool,
    reference: Vec<f64>,
    reference_velocity: Vec<f64>,
    reference_acceleration: Vec<f64>,
    measured: &'a [f64],
    pressure_left: Vec<f64>,
    pressure_right: Vec<f64>,
    current: &'a [f64],
    command: &'a [f64],
    pressure_command_left: Vec<f64>,
    pressure_command_right: Vec<f64>,
    supervisor: Vec<&'static str>,
    voltage_left: Vec<f64>,
    voltage_right: Vec<f64>,
    proxy: Vec<Option<f64>>,
    disturbance: Vec<Option<f64>>,
    velocity_estimate: Vec<Option<f64>>,
    sliding: Vec<Option<f64>>,
    coupling: Vec<Option<f64>>,
    wake_error_ns: i64,
    compute_ns: u64,
    link: crate::hal::LinkStats,
}

fn cycle_json(r: &Record, n: usize, out: &mut Vec<u8>) {
    let m = CycleMsg {
        k: r.k,
        t: r.t_ns as f64 * 1e-9,
        mode: r.mode,
        fresh: r.fresh,
        reference: r.reference[..n].iter().map(|x| x.position).collect(),
        reference_velocity: r.reference[..n].iter().map(|x| x.velocity).collect(),
        reference_acceleration: r.reference[..n].iter().map(|x| x.acceleration).collect(),
        measured: &r.measured[..n],
        pressure_left: r.pressures[..n].iter().map(|p| p[0]).collect(),
        pressure_right: r.pressures[..n].iter().map(|p| p[1]).collect(),
        current: &r.currents[..n],
        command: &r.command[..n],
        pressure_command_left: r.output[..n].iter().map(|p| p[0]).collect(),
        pressure_command_right: r.output[..n].iter().map(|p| p[1]).collect(),
        supervisor: r.supervisor[..n].iter().map(|m| m.name()).collect(),
        voltage_left: r.voltages[..n].iter().map(|v| v[0]).collect(),
        voltage_right: r.voltages[..n].iter().map(|v| v[1]).collect(),
        proxy: r.terms[..n].iter().map(|t| t.proxy).collect(),
        disturbance: r.terms[..n].iter().map(|t| t.disturbance).collect(),
        velocity_estimate: r.terms[..n].iter().map(|t| t.velocity_estimate).collect(),
        sliding: r.terms[..n].iter().map(|t| t.sliding).collect(),
        coupling: r.terms[..n].iter().map(|t| t.coupling).collect(),
        wake_error_ns: r.wake_error_ns,
        compute_ns: r.compute_ns,
        link: r.link,
    };
    out.clear();
    serde_json::to_writer(&mut *out, &m).expect("a struct of numbers serialises");
}

/// A running logger: send items, then `finish`.
pub struct Logger {
    /// Where the cycle sends its records.
    pub sender: SyncSender<LogItem>,
    handle: JoinHandle<Result<u64, String>>,
}

impl Logger {
    /// Opens `path` and starts the logger thread; `metadata` (names, period, ...) goes into
    /// an MCAP metadata record named "pneumarm".
    pub fn start(path: &std::path::Path, joints: usize, metadata: BTreeMap<String, String>) -> Result<Logger, String> {
        let file = File::create(path).map_err(|e| format!("--out {}: {e}", path.display()))?;
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            .profile("pneumarm")
            .create(BufWriter::new(file))
            .map_err(|e| format!("mcap: {e}"))?;
        let cs = w.add_schema("pneumarm.Cycle", "jsonschema", CYCLE_SCHEMA.as_bytes()).map_err(|e| format!("mcap: {e}"))?;
        let es = w.add_schema("pneumarm.Event", "jsonschema", EVENT_SCHEMA.as_bytes()).map_err(|e| format!("mcap: {e}"))?;
        let cycle = w.add_channel(cs, "/pneumarm/cycle", "json", &BTreeMap::new()).map_err(|e| format!("mcap: {e}"))?;
        let ev = w.add_channel(es, "/pneumarm/event", "json", &BTreeMap::new()).map_err(|e| format!("mcap: {e}"))?;
        w.write_metadata(&mcap::records::Metadata { name: "pneumarm".into(), metadata }).map_err(|e| format!("mcap: {e}"))?;
        w.flush().map_err(|e| format!("mcap: {e}"))?;
        let (sender, rx) = sync_channel(CHANNEL_CAPACITY);
        let handle = std::thread::spawn(move || write_loop(w, rx, joints, cycle, ev));
        Ok(Logger { sender, handle })
    }

    /// Closes the channel, waits for the thread, writes the summary; the records written.
    pub fn finish(self) -> Result<u64, String> {
        drop(self.sender);
        self.handle.join().map_err(|_| "logger thread panicked".to_string())?
    }
}

fn write_loop(mut w: mcap::Writer<BufWriter<File>>, rx: Receiver<LogItem>, n: usize, cycle: u16, ev: u16) -> Result<u64, String> {
    let mut buf = Vec::with_capacity(4096);
    let (mut written, mut seq) = (0u64, 0u32);
    let e = |e: mcap::McapError| format!("mcap: {e}");
    for item in rx {
        seq = seq.wrapping_add(1);
        match item {
            LogItem::Cycle(r) => {
                cycle_json(&r, n, &mut buf);
                let t = r.wake_ns;
                let h = mcap::records::MessageHeader { channel_id: cycle, sequence: seq, log_time: t, publish_time: t };
                w.write_to_known_channel(&h, &buf).map_err(e)?;
                written += 1;
                if written % FLUSH_CYCLES == 0 {
                    w.flush().map_err(e)?;
                }
            }
            LogItem::Event(v) => {
                buf.clear();
                serde_json::to_writer(&mut buf, &serde_json::json!({"k": v.k, "t": v.t_ns as f64 * 1e-9, "text": v.text})).expect("json");
                let t = v.wake_ns;
                let h = mcap::records::MessageHeader { channel_id: ev, sequence: seq, log_time: t, publish_time: t };
                w.write_to_known_channel(&h, &buf).map_err(e)?;
                w.flush().map_err(e)?;
            }
        }
    }
    w.finish().map_err(e)?;
    Ok(written)
}
